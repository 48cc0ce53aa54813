"""The viewer's application state: every panel value and the logic behind it, GL-free.

One plain object, :class:`AppState`, holds what the panel shows (render settings, camera,
probe list, screenshot options, the open dialog, messages, jobs) and implements what the
controls do.  The ImGui panel functions (:mod:`relightviewer.gui.panels`) only read it and
call its methods; the window (:mod:`relightviewer.gui.app`) feeds it input and draws what it
says.  Everything here runs without a window or a GL context, so the logic is unit-tested.

The scene itself lives behind a :class:`SceneBackend`: the window's backend wraps the GL
renderer; tests use a recording fake.  File loading and the offline tools run as background
jobs (:mod:`relightviewer.gui.jobs`): the CPU part (reading, resampling, the diffuse probe, the
offline module) runs in the worker, and only the upload is done on the main thread when
:meth:`AppState.poll` sees the job finish.  A job that fails — or an upload that raises —
puts its message in the panel and leaves the scene as it was.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from relightviewer.errors import InputError, RelightError
from relightviewer.gui.dialogs import Dialog, DialogControls
from relightviewer.gui.file_dialogs import NativeBrowser
from relightviewer.gui.jobs import Job, JobRunner
from relightviewer.gui.lighting_controls import BLEND_PROBE, TIME_PROBE, LightingControls
from relightviewer.gui.materials import MATERIAL_PARAM_RANGES, MATERIAL_PARAMS, MATERIAL_PRESETS, PartMaterials
from relightviewer.gui.picker_controls import PickerControls
from relightviewer.gui.screenshots import ScreenshotRequest, Screenshots, next_free_path
from relightviewer.gui.tool_controls import ToolControls
from relightviewer.render.camera import OrbitCamera
from relightviewer.render.settings import MATERIAL_OVERRIDES, SHADINGS, TONEMAPS, WALL_MODES, RenderSettings

if TYPE_CHECKING:
    from relightviewer.lighting.session import LightingSession
    from relightviewer.scene.model import Scene

__all__ = [
    "AppState",
    "SceneBackend",
    "Message",
    "Dialog",
    "ScreenshotRequest",
    "EXPOSURE_RANGE",
    "EXPOSURE_DRAG_SPEED",
    "GAMMA_RANGE",
    "TEXTURE_SLOTS",
    "DRAG_ACTIONS",
    "CAMERA_PRESETS",
    "SHORTCUTS",
    "MATERIAL_PARAMS",
    "MATERIAL_PARAM_RANGES",
    "MATERIAL_PRESETS",
    "BLEND_PROBE",
    "TIME_PROBE",
    "next_free_path",
]

#: Slider ranges (stops, gamma).  The thesis's tone mapper takes any exposure; ±20 stops covers
#: a sun 10^5 brighter than the sky and the darkest interior.
EXPOSURE_RANGE = (-20.0, 20.0)
#: The exposure control's drag speed, stops per pixel: a 170 px drag is 3.4 stops (a photographer's
#: bracket), fine steps of 1/50 stop; the whole range needs Shift (x10) or a typed value.
EXPOSURE_DRAG_SPEED = 0.02
GAMMA_RANGE = (0.1, 10.0)

#: Slots of the wall texture set that *File ▸ Open texture* can replace.
TEXTURE_SLOTS = ("texture", "radiance", "reflectance")

#: Mouse button → camera action (left-drag orbit, right- or middle-drag pan).
DRAG_ACTIONS = {"left": "orbit", "right": "pan", "middle": "pan"}

#: Camera presets (the panel's buttons, keys 1-3): ``name -> (azimuth, elevation)`` degrees about
#: the home target and distance.  Front looks along -Z (the default view's axis), side from +X,
#: top straight down (the camera's elevation limit).
CAMERA_PRESETS = {"front": (0.0, 5.0), "side": (90.0, 5.0), "top": (0.0, 89.0)}

#: Every shortcut of the window (the H overlay lists them; ``view --help`` too).
SHORTCUTS = (
    ("left-drag", "orbit the camera"),
    ("right- or middle-drag", "pan"),
    ("mouse wheel", "zoom (over the panel: scroll it)"),
    ("R", "reset the camera"),
    ("1 / 2 / 3", "camera preset: front / side / top"),
    ("F12", "screenshot (PNG; EXR too if ticked)"),
    ("H", "show / hide this list"),
    ("Esc", "close the open dialog (never quits)"),
    ("Ctrl+Q", "quit (asks first with unsaved changes)"),
    ("double-click a value", "type it (exposure, sliders)"),
)


class SceneBackend(Protocol):
    """What the application needs from the scene: implemented over GL by
    :class:`relightviewer.gui.backend.RendererBackend`, and by ``tests/gui/fakes.py`` without GL.

    Every member is required.  ``lighting`` is the one lighting state (GL-free, used by the
    lighting controls directly).  Methods named ``prepare_*`` are pure CPU work and run in a
    worker thread; the others run on the main thread and leave the scene unchanged when they raise.
    """

    lighting: LightingSession
    revision: int

    @property
    def scene(self) -> Scene | None: ...

    def bounds(self) -> tuple: ...

    def framed_camera(self) -> OrbitCamera: ...

    def prepare_model(self, path: Path, progress) -> Any: ...

    def set_model(self, prepared: Any) -> None: ...

    def prepare_texture(self, path: Path, progress) -> Any: ...

    def prepare_texture_array(self, image, progress) -> Any: ...

    def set_wall_texture(self, slot: str, prepared: Any) -> None: ...

    def part_materials(self) -> list: ...

    def set_part_material(self, index: int, material: Any) -> None: ...

    def scene_snapshot(self) -> Scene | None: ...

    def render(self, camera: OrbitCamera, settings: RenderSettings, width: int, height: int, fbo) -> Any: ...

    def read_ldr(self) -> Any: ...

    def read_hdr(self) -> Any: ...

    def hdr_at(self, x: float, y: float) -> Any: ...

    def model_mask(self) -> Any: ...

    def prepare_occlusion(self, scene: Scene, progress) -> Any: ...

    def set_occlusion(self, prepared: Any) -> bool: ...

    def release(self) -> None: ...


@dataclass
class Message:
    """A line in the panel's message area (``level`` is ``info`` or ``error``)."""

    level: str
    text: str
    time: float = field(default_factory=time.time)


def _clamp(value: float, lo: float, hi: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"not a finite number: {value!r}")
    return min(max(value, lo), hi)


class AppState:
    """All state of the viewer's panel, with the logic of every control.

    Parameters
    ----------
    backend : SceneBackend
        The scene the controls act on.
    settings : RenderSettings, optional
        Initial render settings (``--exposure``, ``--gamma`` from the command line).
    camera : OrbitCamera, optional
        Initial camera (framed on the model by the caller).
    runner : JobRunner, optional
        Where background jobs run (tests may pass their own).
    inputs : list of path, optional
        Files given on the command line; screenshots never overwrite them.
    recent_path : path, optional
        Where the recent-files list is kept between sessions (None: this session only).
    """

    MAX_MESSAGES = 8

    def __init__(self, backend: SceneBackend, settings: RenderSettings | None = None,
                 camera: OrbitCamera | None = None, runner: JobRunner | None = None,
                 inputs=(), recent_path=None):  # fmt: skip
        self.backend = backend
        self.settings = (settings or RenderSettings()).validate()
        self.camera = camera or OrbitCamera()
        self.runner = runner or JobRunner()
        self.inputs: list[Path] = [Path(p) for p in inputs]
        self.messages: deque[Message] = deque(maxlen=self.MAX_MESSAGES)
        #: the modal dialogs, their file choosing and recent files (gui/dialogs.py)
        self.dialogs = DialogControls(self, recent_path)
        self.quit_requested = False
        #: the H overlay listing every shortcut; the frame-time readout (median ms, set by the window)
        self.show_shortcuts = False
        self.frame_ms: float | None = None
        #: view size in pixels and the HDR readout under the cursor
        self.view_size: tuple[int, int] = (1280, 720)
        self.cursor: tuple[float, float] | None = None
        self.readout: tuple[float, float, float] | None = None
        #: counts settings/camera changes: the window redraws only when it moved (tests read it)
        self.revision = 0
        self._drag_button: str | None = None
        #: screen rectangles of the main controls, written by the panels (script hook, tests)
        self.ui_rects: dict[str, tuple[float, float, float, float]] = {}
        #: auto exposure (Reinhard's key value) from the next complete frame; the panel's line
        self.auto_exposure_pending = False
        self._auto_exposure_after: Job | None = None
        self.auto_exposure_info = ""
        #: the lighting controls (probe switch, blend, time of day, sun shadows), the per-part
        #: material controls and the Rectify-wall-photo window
        self.lighting = LightingControls(self)
        self.materials = PartMaterials(self)
        self.rectify_window = PickerControls(self)
        self.screenshots = Screenshots(self)
        self.tools = ToolControls(self)
        #: what "unsaved changes" compares against (Ctrl+Q asks first when the scene differs):
        #: the probe names a saved or opened scene has, and the part materials as last opened/saved
        self._saved_probes: set[str] = set(backend.lighting.probe_names())
        self._saved_materials: list = [m for _, m in self.materials.parts()]
        #: names of the probes given on the command line (files the user has; not "unsaved")
        self.startup_probes: set[str] = set()
        if self.settings.probe is None:
            self.lighting.sync()
        elif self.settings.probe != backend.lighting.current:
            self.lighting.select_probe(self.settings.probe)

    # -- messages ----------------------------------------------------------------------------
    def info(self, text: str) -> None:
        self.messages.append(Message("info", text))

    def error(self, text: str) -> None:
        self.messages.append(Message("error", text))

    @property
    def last_error(self) -> str | None:
        for m in reversed(self.messages):
            if m.level == "error":
                return m.text
        return None

    def changed(self) -> None:
        """Something shown changed: the window draws a new frame."""
        self.revision += 1

    @property
    def probes(self) -> list[str]:
        """The probe switch's entries."""
        return self.lighting.probes

    @property
    def picker(self):
        """The open :class:`~relightviewer.gui.corner_picker.CornerPicker` (None: window closed)."""
        return self.rectify_window.picker

    # -- tone mapping and look ---------------------------------------------------------------
    def set_exposure(self, stops: float) -> None:
        """Exposure in stops, clamped to :data:`EXPOSURE_RANGE` (a uniform update, no CPU work)."""
        value = _clamp(stops, *EXPOSURE_RANGE)
        self.auto_exposure_pending, self.auto_exposure_info = False, ""  # the user's choice wins
        if value != self.settings.exposure:
            self.settings.exposure = value
            self.changed()

    def request_auto_exposure(self, after: Job | None = None) -> None:
        """Set the exposure from the next complete frame (the panel's *auto* button; at start-up
        when no ``--exposure`` was given): the window reads that frame's HDR values back and
        calls :meth:`apply_auto_exposure`.  ``after``: a load whose result must be shown first
        (the files given on the command line), so the exposure fits what the user asked to see."""
        self.auto_exposure_pending = True
        self._auto_exposure_after = after

    def auto_exposure_due(self) -> bool:
        """Whether the frame just drawn is the one to expose from (a request is pending and the
        load it waits for, if any, has been applied)."""
        if not self.auto_exposure_pending:
            return False
        after = self._auto_exposure_after
        return after is None or not self.runner.holds(after)

    def apply_auto_exposure(self, hdr, mask=None) -> float | None:
        """Set the exposure from a linear HDR frame ``(H, W, 3)`` with Reinhard's key-value rule,
        metered on the model's pixels (``mask``, the backend's :meth:`~SceneBackend.model_mask`)
        when it covers enough of the view (:func:`relightviewer.exposure.meter_exposure`), clamped
        to :data:`EXPOSURE_RANGE`; the panel's line says where.  Returns the exposure set, or None
        (a black frame: the exposure stays).  Clears the pending request either way."""
        from relightviewer.exposure import KEY_VALUE, meter_exposure

        self.auto_exposure_pending = False
        self._auto_exposure_after = None
        found, where = meter_exposure(hdr, mask)
        if found is None:
            self.info("auto exposure: the frame is black, exposure left as it was")
            return None
        self.set_exposure(found.exposure)
        self.auto_exposure_info = f"auto: {where}, log-avg {found.log_average:.3g} -> {KEY_VALUE}"
        return self.settings.exposure

    def set_gamma(self, gamma: float) -> None:
        """Display gamma, clamped to :data:`GAMMA_RANGE`."""
        value = _clamp(gamma, *GAMMA_RANGE)
        if value != self.settings.gamma:
            self.settings.gamma = value
            self.changed()

    def _set_choice(self, name: str, value, allowed) -> None:
        if value not in allowed:
            raise InputError(f"{name} must be one of {', '.join(map(str, allowed))}; got {value!r}")
        if getattr(self.settings, name) != value:
            setattr(self.settings, name, value)
            self.changed()

    def set_tonemap(self, name: str) -> None:
        self._set_choice("tonemap", name, TONEMAPS)

    def set_shading(self, name: str) -> None:
        self._set_choice("shading", name, SHADINGS)

    def set_wall_mode(self, mode: str) -> None:
        """Wall texture: ``radiance``, ``reflectance``, ``texture`` or ``compare`` (thirds)."""
        self._set_choice("wall_mode", mode, WALL_MODES)

    def set_material(self, material: str | None) -> None:
        """Force every part to one material type, or ``None`` for each part's own material."""
        self._set_choice("material_override", material, MATERIAL_OVERRIDES)

    def set_env_rotation(self, degrees: float) -> None:
        """Environment yaw in degrees, wrapped to [−180, 180)."""
        value = float(degrees)
        if not math.isfinite(value):
            raise InputError(f"environment rotation must be a finite angle, got {degrees!r}")
        value = (value + 180.0) % 360.0 - 180.0
        if value != self.settings.env_yaw:
            self.settings.env_yaw = value
            self.changed()

    def set_show_background(self, show: bool) -> None:
        if bool(show) != self.settings.show_background:
            self.settings.show_background = bool(show)
            self.changed()

    # -- saving the scene ----------------------------------------------------------------------
    def default_save_folder(self) -> Path:
        """``./relightviewer-scene`` (numbered ``-2``, ``-3`` ... when taken): a user copy."""
        return next_free_path(Path.cwd() / "relightviewer-scene")

    def save_scene_as(self, folder: str | Path, overwrite: bool = False) -> Job:
        """Write the scene as shown — per-part materials, replaced wall textures, its probes — as
        a ``scene.json`` folder (:func:`relightviewer.scene.saving.save_scene`), in the
        background.  The current probe becomes the saved scene's default when it is one of the
        scene's.  Raises :class:`OutputError` at once for a folder that cannot be written (the
        shipped default scene, the scene's own folder, an existing scene without ``overwrite``)."""
        from relightviewer.scene.saving import check_save_folder, save_scene

        text = str(folder).strip()
        if not text:
            raise InputError("give the folder to save the scene into")
        scene = self.backend.scene_snapshot()
        if scene is None:
            raise InputError("there is no scene to save")
        target = Path(text).expanduser()
        check_save_folder(scene, target, overwrite)
        default = self.settings.probe if self.settings.probe in scene.probe_names() else None
        probes = set(scene.probe_names())
        materials = [p.material for p in scene.parts]

        def work(progress):
            return save_scene(scene, target, default_probe=default, overwrite=overwrite, progress=progress)

        def done(job: Job) -> None:
            if self.job_ok(job):
                self._saved_probes |= probes
                self._saved_materials = materials
                self.info(f"scene saved to {job.result.parent} (open it with File > Open model)")

        return self.runner.submit(f"Save scene {target.name}", work, on_done=done)

    # -- camera --------------------------------------------------------------------------------
    def mouse_press(self, button: str) -> None:
        """A button went down over the 3D view (not over the panel): start a drag."""
        if button in DRAG_ACTIONS:
            self._drag_button = button

    def mouse_release(self, button: str) -> None:
        if button == self._drag_button:
            self._drag_button = None

    @property
    def dragging(self) -> str | None:
        """The button of the drag in progress over the view, or None."""
        return self._drag_button

    def mouse_drag(self, dx: float, dy: float) -> None:
        """Move by ``(dx, dy)`` pixels with the drag button down: left orbits, right/middle pans."""
        if self._drag_button is None or (dx == 0 and dy == 0):
            return
        if DRAG_ACTIONS[self._drag_button] == "orbit":
            self.camera.orbit(dx, dy)
        else:
            self.camera.pan(dx, dy, viewport_height=self.view_size[1])
        self.changed()

    def scroll(self, steps: float) -> None:
        """Mouse wheel over the view: positive steps zoom in."""
        if steps:
            self.camera.zoom(steps)
            self.changed()

    def reset_camera(self) -> None:
        self.camera.reset()
        self.changed()

    def camera_preset(self, name: str) -> None:
        """Look from the front, the side or the top (:data:`CAMERA_PRESETS`) at the home target and
        distance (the framed model)."""
        if name not in CAMERA_PRESETS:
            raise InputError(f"camera preset must be one of {', '.join(CAMERA_PRESETS)}; got {name!r}")
        self.camera.reset()
        self.camera.azimuth, self.camera.elevation = CAMERA_PRESETS[name]
        self.camera.orbit(0.0, 0.0)  # clamps the elevation to the camera's limit
        self.changed()

    def toggle_shortcuts(self) -> None:
        self.show_shortcuts = not self.show_shortcuts

    def set_frame_time(self, ms: float | None) -> None:
        """The window's median frame time (shown in the panel; not a change of what is drawn)."""
        self.frame_ms = None if ms is None else float(ms)

    def set_view_size(self, width: int, height: int) -> None:
        size = (max(int(width), 1), max(int(height), 1))
        if size != self.view_size:
            self.view_size = size
            self.changed()

    def set_readout(self, cursor: tuple[float, float] | None, value) -> None:
        """The HDR value under the cursor (linear, before tone mapping); None when off the view."""
        self.cursor = cursor
        self.readout = None if value is None else tuple(float(v) for v in value)

    # -- opening files -------------------------------------------------------------------------
    @staticmethod
    def existing_file(path: str | Path, what: str, folder_ok: bool = False) -> Path:
        """``path`` as a Path that exists (a folder only with ``folder_ok``), or :class:`InputError`."""
        text = str(path).strip()
        if not text:
            raise InputError(f"give the path of the {what} to open")
        p = Path(text).expanduser()
        if not p.exists():
            raise InputError(f"{p}: no such file")
        if p.is_dir() and not folder_ok:
            raise InputError(f"{p}: is a folder, not a {what} file")
        return p

    def open_job(self, what: str, path, prepare, on_done, after: Job | None) -> Job:
        """Record ``path`` (checked) as an input and prepare it in the background job
        "Open {what} {name}": ``prepare(p, progress)``, then ``on_done(job)`` (after ``after``)."""
        p = self.existing_file(path, what, folder_ok=what == "model")  # a scene folder is a model
        self.inputs.append(p)
        return self.runner.submit(
            f"Open {what} {p.name}", lambda progress: prepare(p, progress), on_done=on_done, after=after
        )

    def open_probe(self, path: str | Path, after: Job | None = None) -> Job:
        """Load a probe file (any layout) in the background; when done it is added to the probe
        switch and selected.  ``after``: apply only once that job has been applied."""
        return self.lighting.open_probe(path, after)

    def open_model(self, path: str | Path, after: Job | None = None) -> Job:
        """Load a model (OBJ, glTF/GLB, PLY, or a scene folder/scene.json) in the background."""
        return self.open_job("model", path, self.backend.prepare_model, self._apply_model, after)

    def _apply_model(self, job: Job) -> None:
        if not self.job_ok(job):
            return
        try:
            self.backend.set_model(job.result)
        except RelightError as exc:
            self.error(str(exc))
            return
        self.camera.frame(*self.backend.bounds())  # the reset button returns here
        self.materials.selected_part = 0
        self.materials.remember_loaded()
        self._saved_materials = [m for _, m in self.materials.parts()]
        scene = self.backend.scene
        self._saved_probes |= set(scene.probe_names()) if scene is not None else set()
        self.lighting.scene_changed()
        self.changed()
        self.info(f"model loaded ({job.elapsed:.1f} s)")

    def open_texture(self, path: str | Path, slot: str = "texture", after: Job | None = None) -> Job:
        """Replace one slot of the wall texture set (``texture``, ``radiance``, ``reflectance``)
        with an image file, in the background; the wall switch moves to that slot."""
        if slot not in TEXTURE_SLOTS:
            raise InputError(f"texture slot must be one of {', '.join(TEXTURE_SLOTS)}; got {slot!r}")
        return self.open_job("texture", path, self.backend.prepare_texture,
                             lambda job: self._apply_texture(job, slot), after)  # fmt: skip

    def _apply_texture(self, job: Job, slot: str) -> None:
        if not self.job_ok(job):
            return
        try:
            self.backend.set_wall_texture(slot, job.result)
        except RelightError as exc:
            self.error(str(exc))
            return
        self.settings.wall_mode = slot
        self.changed()
        self.info(f"wall {slot} replaced ({job.elapsed:.1f} s)")

    def job_ok(self, job: Job) -> bool:
        """Whether a finished job succeeded; a failure or a cancel becomes a panel message."""
        if job.state == "done":
            return True
        if job.state == "cancelled":
            self.info(job.error or f"{job.name}: cancelled")
        else:
            self.error(job.error or f"{job.name}: failed")
            if job.traceback:  # a bug: keep the traceback visible on the console
                import sys

                print(job.traceback, file=sys.stderr)
        return False

    # -- offline tools -------------------------------------------------------------------------
    def run_tool(self, key: str, values: dict) -> Job:
        """Run an offline tool in the background and load its result (:meth:`ToolControls.run`)."""
        return self.tools.run(key, values)

    # -- dialogs (gui/dialogs.py) ----------------------------------------------------------------
    @property
    def dialog(self) -> Dialog | None:  # the open one: state.dialogs.current
        return self.dialogs.current

    @dialog.setter
    def dialog(self, value: Dialog | None) -> None:
        self.dialogs.current = value

    def open_dialog(self, kind: str) -> Dialog:
        return self.dialogs.open(kind)

    def submit_dialog(self) -> bool:
        return self.dialogs.submit()

    def close_dialog(self) -> None:
        self.dialogs.close()

    def browse(self, field: str = "path", mode: str = "open") -> NativeBrowser:
        return self.dialogs.browse(field, mode)

    # -- per frame -----------------------------------------------------------------------------
    def poll(self) -> list[Job]:
        """Apply finished jobs (main thread, once a frame); start looking for a new probe's sun."""
        handed = self.runner.poll()
        self.lighting.poll()
        self.dialogs.poll()
        return handed

    @property
    def jobs(self) -> list[Job]:
        return self.runner.active

    def loading_jobs(self) -> list[Job]:
        """Running jobs that change what is shown (all but the sun look-ups, which only enable
        the sun-shadows checkbox while shadows are off)."""
        sun = set(map(id, self.lighting.sun_jobs())) if not self.settings.sun_shadows else set()
        return [j for j in self.runner.active if id(j) not in sun]

    def request_quit(self) -> None:
        """Quit now (no question asked): cancel the jobs; the window closes after this frame."""
        self.runner.cancel_all()
        self.quit_requested = True

    def ask_quit(self) -> bool:
        """Ctrl+Q and File > Quit (:meth:`DialogControls.ask_quit`)."""
        return self.dialogs.ask_quit()

    def unsaved_changes(self) -> list[str]:
        """What quitting would lose, one phrase each: part materials edited since the scene was
        opened or saved, probes opened or computed that no saved scene holds (blends and the time
        of day are derived from the scene's own probes and are not counted)."""
        out = []
        now = [m for _, m in self.materials.parts()]
        edited = [name for (name, m), old in zip(self.materials.parts(), self._saved_materials) if m != old]
        if len(now) == len(self._saved_materials) and edited:
            out.append(f"edited materials ({', '.join(edited)})")
        probes = [n for n in self.lighting.source_probes() if n not in self._saved_probes | self.startup_probes]
        if probes:
            out.append(f"{len(probes)} loaded probe{'s' if len(probes) > 1 else ''} ({', '.join(probes)})")
        return out

    def snapshot(self) -> dict:
        """The state as plain data (:func:`relightviewer.gui.report.state_report`)."""
        from relightviewer.gui.report import state_report

        return state_report(self)
