"""The *Rectify wall photo* window's logic: open a photo or the last reflectance map, pick four
corners, rectify into a wall slot or a file (GL-free; the window is
:func:`relightviewer.gui.panels.draw_rectify_window`, the corner maths
:class:`relightviewer.gui.corner_picker.CornerPicker`)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from relightviewer.errors import InputError, RelightError
from relightviewer.gui.jobs import Job

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState, Dialog

__all__ = ["PickerControls"]


class PickerControls:
    """The corner picker of one :class:`~relightviewer.gui.state.AppState`."""

    def __init__(self, app: AppState) -> None:
        self.app = app
        #: the open CornerPicker (None: the window is closed); the reflectance tool's last map in
        #: the photos' frame (the picker can rectify it)
        self.picker: Any = None
        self.last_reflectance: Any = None
        self._job: Job | None = None

    def open_file(self, path: str | Path) -> Job:
        """Read a photo (LDR codes / 255) or a radiance/reflectance map (HDR) in the background
        and show it in the *Rectify wall photo* window."""
        p = self.app.existing_file(path, "photo")

        def work(progress):
            from relightviewer.gui.corner_picker import CornerPicker
            from relightviewer.imageio import read_image_info

            progress(0.1, f"reading {p.name}")
            image, info = read_image_info(p)
            picker = CornerPicker(image, name=p.name, hdr=info["format"] != "ldr", source=p)
            progress(0.7, "preview")
            picker.make_preview()
            return picker

        self._job = self.app.runner.submit(f"Open {p.name} to rectify", work, on_done=self._apply)
        return self._job

    def _apply(self, job: Job) -> None:
        if not self.app.job_ok(job):
            return
        self.show(job.result)

    def show(self, picker) -> None:
        """Open the *Rectify wall photo* window on a :class:`~relightviewer.gui.corner_picker.CornerPicker`
        (its view is fitted to the canvas on the first frame)."""
        picker.fit()
        picker.needs_fit = True
        self.picker = picker

    def open_reflectance(self) -> Job:
        """Show the reflectance map the tool computed last (in the photos' frame) to rectify it
        (its preview is made in the background)."""
        from relightviewer.gui.corner_picker import CornerPicker

        if self.last_reflectance is None:
            raise InputError("no reflectance map computed yet: run Tools > Compute reflectance map first")
        image = self.last_reflectance

        def work(progress):
            picker = CornerPicker(image, name="reflectance map", hdr=True)
            picker.make_preview()
            return picker

        self._job = self.app.runner.submit("Open the reflectance map to rectify", work,
                                              on_done=self._apply)  # fmt: skip
        return self._job

    def close(self) -> None:
        self.picker = None

    def rectify(self) -> Job:
        """Rectify the picker's image with its four corners to its output size in the background;
        the result replaces the wall slot ``picker.load_as`` and/or is written to ``picker.save_path``."""
        picker = self.picker
        if picker is None:
            raise InputError("Rectify wall photo: no image open")
        problem = picker.problem()
        if problem is not None:
            raise InputError(f"Rectify wall photo: {problem}")
        corners, size = picker.corners_array(), picker.output_size()
        slot = picker.load_as
        from relightviewer.gui.state import TEXTURE_SLOTS

        if slot not in (*TEXTURE_SLOTS, "none"):
            raise InputError(f"Rectify wall photo: load as one of {', '.join(TEXTURE_SLOTS)} or none; got {slot!r}")
        out = Path(picker.save_path).expanduser() if str(picker.save_path).strip() else None
        if slot == "none" and out is None:
            raise InputError("Rectify wall photo: give a file to save to, or a wall slot to load the result into")
        if out is not None:
            from relightviewer.imageio import check_outputs

            if not out.parent.is_dir():
                raise InputError(f"Rectify wall photo: {out}: the folder {out.parent} does not exist")
            check_outputs([out], [q for q in (picker.source, *self.app.inputs) if q is not None])
        picker.linear_image()  # a bad encoding is a user error here, not in the worker
        name = picker.name

        def work(progress):
            from relightviewer.intrinsic.rectify import rectify

            texture = rectify(picker.linear_image(), corners, size, progress=lambda f, m="": progress(0.8 * f, m))
            if out is not None:
                from relightviewer.imageio import write_image

                progress(0.8, f"writing {out.name}")
                write_image(out, texture)
            prepared = None if slot == "none" else self.app.backend.prepare_texture_array(texture, progress)
            return texture, prepared

        def done(job: Job) -> None:
            if not self.app.job_ok(job):
                return
            texture, prepared = job.result
            if prepared is not None:
                try:
                    self.app.backend.set_wall_texture(slot, prepared)
                except RelightError as exc:
                    self.app.error(str(exc))
                    return
                self.app.settings.wall_mode = slot
                self.app.changed()
            h, w = texture.shape[:2]
            where = ([f"wall {slot}"] if prepared is not None else []) + ([str(out)] if out is not None else [])
            self.app.info(f"{name} rectified to {w}x{h} ({job.elapsed:.1f} s): {', '.join(where)}")

        return self.app.runner.submit(f"Rectify {name}", work, on_done=done)

    def to_reflectance_tool(self) -> Dialog:
        """Open *Compute reflectance map* with the picked corners (and size) filled in."""
        picker = self.picker
        if picker is None or picker.problem() is not None:
            raise InputError(f"Rectify wall photo: {picker.problem() if picker else 'no image open'}")
        dialog = self.app.open_dialog("tool:reflectance")
        dialog.fields["corners"] = picker.corners_text()
        w, h = picker.output_size()
        dialog.fields["size"] = f"{w}x{h}"
        return dialog
