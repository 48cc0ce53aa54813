"""Screenshots of the viewer: the request the window serves after the next frame, numbered file
names that never replace an existing file, the write in a background job (GL-free).

A relative file name goes into the screenshot folder (the panel's *folder* field, remembered
between sessions by :mod:`relightviewer.gui.settings`; empty: the current folder, as before).
The PNG has an alpha channel when the background is see-through
(``RenderSettings.background_opacity`` < 1)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from relightviewer.errors import InputError, OutputError
from relightviewer.gui.jobs import Job

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["Screenshots", "ScreenshotRequest", "next_free_path"]


@dataclass
class ScreenshotRequest:
    """A screenshot the window takes after the next frame: a PNG, and an EXR if ``exr`` is set."""

    png: Path
    exr: Path | None = None


def next_free_path(png: Path, exr: bool = False) -> Path:
    """``png`` if neither it (nor its ``.exr`` when ``exr``) exists, else the first free of
    ``stem-2.png``, ``stem-3.png``, ... (screenshots never replace an earlier one)."""

    def taken(p: Path) -> bool:
        return p.exists() or (exr and p.with_suffix(".exr").exists())

    if not taken(png):
        return png
    n = 2
    while taken(png.with_name(f"{png.stem}-{n}{png.suffix}")):
        n += 1
    return png.with_name(f"{png.stem}-{n}{png.suffix}")


class Screenshots:
    """The screenshot controls of one :class:`~relightviewer.gui.state.AppState`: the panel's file
    name and EXR option, and the request pending for the next frame."""

    def __init__(self, app: AppState) -> None:
        self.app = app
        self.path = "screenshot.png"
        #: where a relative :attr:`path` goes ("": the current folder)
        self.folder = ""
        self.exr = False
        self.pending: ScreenshotRequest | None = None

    def target(self, path: str | Path | None = None) -> Path:
        """The file a screenshot named ``path`` (default: the panel's file name) goes to before
        numbering: inside :attr:`folder` when relative."""
        png = Path(self.path if path is None else path).expanduser()
        if not png.is_absolute() and str(self.folder).strip():
            png = Path(str(self.folder).strip()).expanduser() / png
        return png

    def request(self, path: str | Path | None = None, exr: bool | None = None) -> ScreenshotRequest:
        """Ask the window for a PNG of the shown (tone-mapped) view, and the linear HDR frame
        as an EXR beside it (same name, ``.exr``) when ``exr`` is set.

        Without ``path`` (the panel's button, F12) the panel's file name is used; a relative
        name goes into :attr:`folder`.  A file that exists is never replaced: the next free
        number is taken (``screenshot-2.png``, ...).  Raises :class:`InputError` for a path that
        is not a ``.png`` and :class:`OutputError` for one that would overwrite an input or
        whose folder does not exist.
        """
        png = self.target(path)
        want_exr = self.exr if exr is None else bool(exr)
        if png.suffix.lower() != ".png":
            raise InputError(f"{png}: a screenshot is written as PNG; give a file name ending in .png")
        if not png.parent.is_dir():
            raise OutputError(f"{png}: the folder {png.parent} does not exist")
        png = next_free_path(png, want_exr)  # never replace an existing file: number the next one
        request = ScreenshotRequest(png, png.with_suffix(".exr") if want_exr else None)
        outputs = [request.png] + ([request.exr] if request.exr else [])
        from relightviewer.imageio import check_outputs

        check_outputs(outputs, self.app.inputs)
        self.pending = request
        return request

    def take_pending(self) -> ScreenshotRequest | None:
        """The window calls this after drawing a frame; returns the request once."""
        request, self.pending = self.pending, None
        return request

    def save(self, request: ScreenshotRequest, ldr, hdr=None) -> Job:
        """Write the frame the window read back, in a background job (EXR of a 1080p frame
        takes a moment).  ``ldr`` is ``(H, W, 3) uint8`` as shown, ``hdr`` ``(H, W, 3) float32``."""
        import numpy as np

        from relightviewer.imageio import write_image

        ldr = np.ascontiguousarray(ldr)
        if request.exr is not None and hdr is None:
            raise InputError("an EXR screenshot needs the HDR frame")

        def work(progress):
            if request.png.exists() or (request.exr is not None and request.exr.exists()):
                # written meanwhile (another shot of the same name, another program): the next number
                request.png = next_free_path(request.png, request.exr is not None)
                request.exr = request.png.with_suffix(".exr") if request.exr is not None else None
            progress(0.0, f"writing {request.png.name}")
            write_image(request.png, ldr)
            if request.exr is not None:
                progress(0.5, f"writing {request.exr.name}")
                write_image(request.exr, np.asarray(hdr, dtype=np.float32))
            progress(1.0, "written")
            return request

        def done(job: Job) -> None:
            if job.state == "done":
                names = str(request.png) + (f" and {request.exr}" if request.exr else "")
                self.app.info(f"screenshot written: {names}")
            else:
                self.app.error(job.error or "screenshot failed")

        return self.app.runner.submit(f"Screenshot {request.png.name}", work, on_done=done)
