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
from typing import Any, Protocol

from relightviewer.errors import InputError, OutputError, RelightError
from relightviewer.gui.jobs import Job, JobRunner
from relightviewer.render.camera import OrbitCamera
from relightviewer.render.settings import (
    MATERIAL_OVERRIDES,
    SHADINGS,
    TONEMAPS,
    WALL_MODES,
    RenderSettings,
)

__all__ = [
    "AppState",
    "SceneBackend",
    "Message",
    "Dialog",
    "ScreenshotRequest",
    "EXPOSURE_RANGE",
    "GAMMA_RANGE",
    "TEXTURE_SLOTS",
    "DRAG_ACTIONS",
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
GAMMA_RANGE = (0.1, 10.0)

#: Slots of the wall texture set that *File ▸ Open texture* can replace.
TEXTURE_SLOTS = ("texture", "radiance", "reflectance")

#: Mouse button → camera action (left-drag orbit, right- or middle-drag pan).
DRAG_ACTIONS = {"left": "orbit", "right": "pan", "middle": "pan"}

#: Names of the derived probes in the probe switch: the two-probe blend and the time of day.
BLEND_PROBE = "blend"
TIME_PROBE = "time of day"

#: The parameters each material type's shader reads (:class:`relightviewer.scene.Material`):
#: every type multiplies the base texture by ``albedo``; mirror and glossy reflect with Schlick
#: Fresnel from ``f0``, glossy blurs by ``roughness``; glass reflects with dielectric Fresnel from
#: ``ior`` and shows the interior through ``tint``.
MATERIAL_PARAMS = {
    "diffuse": ("albedo",),
    "glass": ("albedo", "ior", "tint"),
    "mirror": ("albedo", "f0"),
    "glossy": ("albedo", "f0", "roughness"),
}

#: Panel ranges of the material parameters (colours per channel).  Albedo, f0 and tint ≤ 1 keep
#: the surface energy-conserving (no brighter than its environment, the white-furnace test).
MATERIAL_PARAM_RANGES = {"albedo": (0.0, 1.0), "f0": (0.0, 1.0), "tint": (0.0, 1.0), "ior": (1.0, 3.0),
                         "roughness": (0.0, 1.0)}  # fmt: skip

#: Named starting points for a part (the panel's preset list): ``name -> (type, parameters)``.
#: Metal f0 values are the usual linear reflectances at normal incidence (iron/steel ≈ 0.56,
#: aluminium ≈ 0.91, copper ≈ (0.95, 0.64, 0.54)); metals have no diffuse part (albedo 0).
MATERIAL_PRESETS: dict[str, tuple[str, dict]] = {
    "painted wood (white)": ("diffuse", {"albedo": (0.80, 0.78, 0.72)}),
    "painted wood (green)": ("diffuse", {"albedo": (0.10, 0.30, 0.12)}),
    "bare texture": ("diffuse", {"albedo": (1.0, 1.0, 1.0)}),
    "window glass": ("glass", {"albedo": (1.0, 1.0, 1.0), "ior": 1.52, "tint": (0.6, 0.7, 0.7)}),
    "clear glass": ("glass", {"albedo": (1.0, 1.0, 1.0), "ior": 1.5, "tint": (0.9, 0.95, 0.95)}),
    "exposed metal (steel)": ("glossy", {"albedo": (0.0, 0.0, 0.0), "f0": (0.56, 0.57, 0.58), "roughness": 0.35}),
    "weathered copper": ("glossy", {"albedo": (0.0, 0.0, 0.0), "f0": (0.95, 0.64, 0.54), "roughness": 0.5}),
    "aluminium": ("glossy", {"albedo": (0.0, 0.0, 0.0), "f0": (0.91, 0.92, 0.92), "roughness": 0.2}),
    "polished metal (mirror)": ("mirror", {"albedo": (0.0, 0.0, 0.0), "f0": (0.9, 0.9, 0.9)}),
}


class SceneBackend(Protocol):
    """What the application needs from the scene (implemented over the GL renderer by the app).

    Methods named ``prepare_*`` are pure CPU work and run in a worker thread; the others run on
    the main thread and must leave the scene unchanged when they raise.
    """

    def probe_names(self) -> list[str]: ...

    def prepare_probe(self, path: Path, progress) -> Any: ...

    def prepare_probe_array(self, name: str, image, progress, diffuse=None) -> Any: ...

    def add_probe(self, prepared: Any) -> str: ...

    def prepare_model(self, path: Path, progress) -> Any: ...

    def set_model(self, prepared: Any) -> None: ...

    def prepare_texture(self, path: Path, progress) -> Any: ...

    def prepare_texture_array(self, image, progress) -> Any: ...

    def set_wall_texture(self, slot: str, prepared: Any) -> None: ...

    # optional (a backend without them has no per-part materials / no saving):
    # part_materials() -> list[(part name, Material)]; set_part_material(index, Material);
    # scene_snapshot() -> Scene (a copy safe to read in a worker while the scene is edited)


@dataclass
class Message:
    """A line in the panel's message area (``level`` is ``info`` or ``error``)."""

    level: str
    text: str
    time: float = field(default_factory=time.time)


@dataclass
class Dialog:
    """An open modal dialog: a file to open, a tool's inputs, or the screenshot options.

    ``kind`` is ``"open_probe"``, ``"open_model"``, ``"open_texture"``, ``"screenshot"``,
    ``"save_scene"``, ``"rectify"`` (the photo for the corner picker) or ``"tool:<key>"``;
    ``fields`` maps field names to the (text) values being edited.
    """

    kind: str
    title: str
    fields: dict[str, Any]
    error: str | None = None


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
    """

    MAX_MESSAGES = 8

    def __init__(self, backend: SceneBackend, settings: RenderSettings | None = None,
                 camera: OrbitCamera | None = None, runner: JobRunner | None = None,
                 inputs=()):  # fmt: skip
        self.backend = backend
        self.settings = (settings or RenderSettings()).validate()
        self.camera = camera or OrbitCamera()
        self.runner = runner or JobRunner()
        self.inputs: list[Path] = [Path(p) for p in inputs]
        self.probes: list[str] = list(backend.probe_names())
        if self.settings.probe is None and self.probes:
            current = getattr(backend, "current_probe", lambda: None)()
            self.settings.probe = current if current in self.probes else self.probes[0]
        self.messages: deque[Message] = deque(maxlen=self.MAX_MESSAGES)
        self.dialog: Dialog | None = None
        self.screenshot_path = "screenshot.png"
        self.screenshot_exr = False
        self.pending_screenshot: ScreenshotRequest | None = None
        self.quit_requested = False
        #: view size in pixels and the HDR readout under the cursor
        self.view_size: tuple[int, int] = (1280, 720)
        self.cursor: tuple[float, float] | None = None
        self.readout: tuple[float, float, float] | None = None
        #: counts settings/camera changes: the window redraws only when it moved (tests read it)
        self.revision = 0
        self._drag_button: str | None = None
        #: screen rectangles of the main controls, written by the panels (script hook, tests)
        self.ui_rects: dict[str, tuple[float, float, float, float]] = {}
        self._tool_availability: tuple[float, dict] | None = None
        #: the part whose material the panel edits, and the materials the scene was loaded with
        self.selected_part = 0
        self._loaded_materials: list = []
        #: per part and type, the last parameters used (switching type back restores them)
        self._type_memory: dict[tuple[int, str], Any] = {}
        self._remember_loaded_materials()
        #: probe blend: the two probes and the weight of B (None until the panel sets one)
        self.blend: tuple[str, str, float] | None = None
        self._blend_sources: dict[tuple[str, str], tuple[Any, Any]] = {}
        self._blend_job: Job | None = None
        #: time of day: the scene's day of probes (loaded on first use), the hour asked for and
        #: the one shown, and what the panel says about it
        self.day: Any = None
        self.hour: float | None = None
        self.hour_shown: float | None = None
        self.day_info: str = ""
        self._day_job: Job | None = None
        self._hour_job: Job | None = None
        #: auto exposure (Reinhard's key value) from the next complete frame; the panel's line
        self.auto_exposure_pending = False
        self._auto_exposure_after: Job | None = None
        self.auto_exposure_info = ""
        #: sun look-ups running, by probe name
        self._sun_jobs: dict[str, Job] = {}
        self._sun_failed: set[str] = set()
        #: the Rectify-wall-photo window's corners and view (None: closed); the reflectance
        #: tool's last map in the photos' frame (the picker can rectify it); each tool's last inputs
        self.picker: Any = None
        self.last_reflectance: Any = None
        self._tool_values: dict[str, dict] = {}
        self._picker_job: Job | None = None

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

    def _changed(self) -> None:
        self.revision += 1

    # -- tone mapping and look ---------------------------------------------------------------
    def set_exposure(self, stops: float) -> None:
        """Exposure in stops, clamped to :data:`EXPOSURE_RANGE` (a uniform update, no CPU work)."""
        value = _clamp(stops, *EXPOSURE_RANGE)
        self.auto_exposure_pending, self.auto_exposure_info = False, ""  # the user's choice wins
        if value != self.settings.exposure:
            self.settings.exposure = value
            self._changed()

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

    def apply_auto_exposure(self, hdr) -> float | None:
        """Set the exposure from a linear HDR frame ``(H, W, 3)`` with Reinhard's key-value rule
        (:func:`relightviewer.exposure.key_value_exposure`: key 0.18, the brightest
        1 % left out), clamped to :data:`EXPOSURE_RANGE`.  Returns the exposure set, or None
        (a black frame: the exposure stays).  Clears the pending request either way."""
        from relightviewer.exposure import IGNORE_BRIGHTEST, KEY_VALUE, key_value_exposure

        self.auto_exposure_pending = False
        self._auto_exposure_after = None
        found = key_value_exposure(hdr, KEY_VALUE, IGNORE_BRIGHTEST)
        if found is None:
            self.info("auto exposure: the frame is black, exposure left as it was")
            return None
        self.set_exposure(found.exposure)
        self.auto_exposure_info = f"auto: log-average {found.log_average:.3g} -> {KEY_VALUE}"
        return self.settings.exposure

    def set_gamma(self, gamma: float) -> None:
        """Display gamma, clamped to :data:`GAMMA_RANGE`."""
        value = _clamp(gamma, *GAMMA_RANGE)
        if value != self.settings.gamma:
            self.settings.gamma = value
            self._changed()

    def _set_choice(self, name: str, value, allowed) -> None:
        if value not in allowed:
            raise InputError(f"{name} must be one of {', '.join(map(str, allowed))}; got {value!r}")
        if getattr(self.settings, name) != value:
            setattr(self.settings, name, value)
            self._changed()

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
            self._changed()

    def set_show_background(self, show: bool) -> None:
        if bool(show) != self.settings.show_background:
            self.settings.show_background = bool(show)
            self._changed()

    # -- sun shadows ---------------------------------------------------------------------------
    def sun_shadows_supported(self) -> bool:
        """Whether the renderer has the directional sun light with a shadow map."""
        fn = getattr(self.backend, "has_sun_api", None)
        return bool(fn()) if fn is not None else False

    def sun_available(self) -> bool | None:
        """Whether the current lighting has a detected sun (True / False), None while a worker
        is still looking (:meth:`poll` starts it for each new probe)."""
        fn = getattr(self.backend, "sun_status", None)
        return fn(self.settings.probe) if fn is not None else None

    def set_sun_shadows(self, on: bool) -> None:
        """Light with the probe's sun as a directional light with a shadow map
        (``RenderSettings.sun_shadows``).  Raises :class:`InputError` when the renderer has no
        sun light or the current probe has no detected sun."""
        on = bool(on)
        if on and not self.sun_shadows_supported():
            raise InputError("this renderer has no sun light, so no sun shadows")
        if on and self.sun_available() is False:
            raise InputError(f"probe {self.settings.probe!r} has no detected sun, so there are no sun shadows")
        if on != self.settings.sun_shadows:
            self.settings.sun_shadows = on
            self._changed()

    def _check_sun(self) -> None:
        """Look for the current probe's sun in a worker once (the checkbox's state; the split the
        shadowed frame lights with), so the main thread never splits a probe."""
        if not self.sun_shadows_supported() or self.sun_available() is not None:
            return
        sources = getattr(self.backend, "sun_sources", lambda n: [] if n is None else [n])(self.settings.probe)
        for name in sources:
            self._check_sun_of(name)

    def _check_sun_of(self, name: str) -> None:
        if name in self._sun_jobs or name in self._sun_failed or self.backend.sun_status(name) is not None:
            return
        ready = getattr(self.backend, "probe_ready", None)
        if ready is not None and not ready(name):
            return  # still loading; looked for once it is on the GPU

        def done(job: Job) -> None:
            self._sun_jobs.pop(name, None)
            if not self._job_ok(job):
                self._sun_failed.add(name)  # not again for this name (the message says why)
            else:
                try:
                    self.backend.set_sun_split(job.result)
                except RelightError as exc:
                    self.error(str(exc))
                    return
                self._changed()

        self._sun_jobs[name] = self.runner.submit(
            f"Find the sun in {name}", lambda progress: self.backend.prepare_sun_split(name, progress), on_done=done,
        )  # fmt: skip

    def select_probe(self, name: str) -> Job | None:
        """Light with (and show) the probe ``name`` — one of :attr:`probes`.

        A probe that is not on the GPU yet (a scene probe used for the first time) is prepared in
        a background job and selected when it is ready; that job is returned."""
        if name not in self.probes:
            raise InputError(f"no probe named {name!r}; loaded: {', '.join(self.probes) or 'none'}")
        ready = getattr(self.backend, "probe_ready", None)
        if ready is not None and not ready(name):
            return self.runner.submit(
                f"Load probe {name}", lambda progress: self.backend.prepare_scene_probe(name, progress),
                on_done=self._apply_probe,
            )  # fmt: skip
        if self.settings.probe != name:
            self.settings.probe = name
            self._changed()
        return None

    # -- probe blend and time of day -----------------------------------------------------------
    def _source_probes(self) -> list[str]:
        return [p for p in self.probes if p not in (BLEND_PROBE, TIME_PROBE)]

    def set_blend(self, a: str, b: str, weight: float) -> Job | None:
        """Light with ``(1 − weight)·A + weight·B`` (a sunny and an overcast probe give a hazy
        sky), shown as the probe :data:`BLEND_PROBE`.  The diffuse lighting of the blend is the
        blend of the two probes' diffuse lighting (linearity), not recomputed.  The first use of
        a pair prepares both probes in a background job (returned); after that a weight change
        is applied at once."""
        from relightviewer.lighting import check_weight

        sources = self._source_probes()
        for name in (a, b):
            if name not in sources:
                raise InputError(f"no probe named {name!r} to blend; loaded: {', '.join(sources) or 'none'}")
        w = check_weight(weight)
        self.blend = (a, b, w)
        if (a, b) in self._blend_sources:
            self._apply_blend()
            return None
        if self._blend_job is not None and self._blend_job.state == "running":
            return self._blend_job  # it applies the latest self.blend when done

        def work(progress):
            pa = self.backend.prepared_probe(a, lambda f, m="": progress(0.5 * f, m))
            pb = self.backend.prepared_probe(b, lambda f, m="": progress(0.5 + 0.5 * f, m))
            return (a, b), (pa, pb)

        def done(job: Job) -> None:
            self._blend_job = None
            if not self._job_ok(job):
                return
            key, pair = job.result
            self._blend_sources[key] = pair
            if self.blend is None:
                return
            if (self.blend[0], self.blend[1]) in self._blend_sources:
                self._apply_blend()
            else:  # the user picked another pair meanwhile
                self.set_blend(*self.blend)

        self._blend_job = self.runner.submit(f"Blend {a} + {b}", work, on_done=done)
        return self._blend_job

    def _apply_blend(self) -> None:
        a, b, w = self.blend
        pa, pb = self._blend_sources[(a, b)]
        try:
            show = getattr(self.backend, "show_blend", None)
            if show is not None:  # the renderer blends on the GPU
                name = show(pa, pb, w, BLEND_PROBE)
            else:
                name = self.backend.add_probe(self.backend.blend_prepared(pa, pb, w, BLEND_PROBE))
        except RelightError as exc:
            self.error(str(exc))
            return
        if name not in self.probes:
            self.probes.append(name)
        self.settings.probe = name
        self._changed()

    def time_range(self) -> tuple[float, float] | None:
        """``(first, last)`` capture hour of the scene's timed probes, or None (no slider)."""
        fn = getattr(self.backend, "probe_times", None)
        times = sorted(fn().values()) if fn is not None else []
        return (times[0], times[-1]) if len(times) >= 2 else None

    def set_hour(self, hour: float) -> Job | None:
        """Light with the scene's day of probes at ``hour`` (local solar time), shown as the probe
        :data:`TIME_PROBE`: neighbouring probes cross-faded and the sun moved along its path
        (:class:`relightviewer.lighting.TimeOfDay`).  Runs in the background (the day is loaded
        on first use); while the slider moves only the latest hour is computed next."""
        span = self.time_range()
        if span is None:
            raise InputError("this scene has no probes with capture times (\"time\" in scene.json)")
        self.hour = _clamp(hour, *span)
        if self.day is None:
            if self._day_job is None:
                def done(job: Job) -> None:
                    self._day_job = None
                    if self._job_ok(job):
                        upload = getattr(self.backend, "set_time_of_day", None)
                        if upload is not None and hasattr(self.backend, "show_hour"):
                            try:
                                upload(job.result, TIME_PROBE)
                            except RelightError as exc:
                                self.error(str(exc))
                                return
                        self.day = job.result
                        self._next_hour()

                self._day_job = self.runner.submit("Load time of day", self.backend.prepare_time_of_day,
                                                   on_done=done)  # fmt: skip
            return self._day_job
        return self._next_hour()

    def _next_hour(self) -> Job | None:
        if self._hour_job is not None or self.hour is None or self.hour == self.hour_shown or self.day is None:
            return self._hour_job
        hour, day = self.hour, self.day
        show = getattr(self.backend, "show_hour", None)
        if show is not None:  # the renderer's sun light: a uniform update, no probe converted
            try:
                lighting = show(day, hour)
            except RelightError as exc:
                self.error(str(exc))
                return None
            if TIME_PROBE not in self.probes:
                self.probes.append(TIME_PROBE)
            self.settings.probe = TIME_PROBE
            self.hour_shown = hour
            self.day_info = self._describe(lighting)
            self._changed()
            return None

        def done(job: Job) -> None:
            self._hour_job = None
            if self._job_ok(job):
                prepared, lighting = job.result
                try:
                    name = self.backend.add_probe(prepared)
                except RelightError as exc:
                    self.error(str(exc))
                    return
                if name not in self.probes:
                    self.probes.append(name)
                self.settings.probe = name
                self.hour_shown = hour
                self.day_info = self._describe(lighting)
                self._changed()
            self._next_hour()  # the slider moved on meanwhile: compute the latest hour

        self._hour_job = self.runner.submit(
            f"Time of day {hour:.2f} h",
            lambda progress: self.backend.prepare_hour(day, hour, TIME_PROBE, progress), on_done=done,
        )  # fmt: skip
        return self._hour_job

    def _describe(self, lighting) -> str:
        day = self.day
        names = getattr(day, "names", None)
        text = ""
        if names is not None and hasattr(lighting, "lower"):
            if lighting.lower == lighting.upper:
                text = f"probe {names[lighting.lower]}"
            else:
                text = f"{names[lighting.lower]} -> {names[lighting.upper]} ({lighting.weight:.2f})"
        sun = getattr(lighting, "sun", None)
        if sun is not None:
            elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(sun.direction[1])))))
            text += f"; sun at {elevation:.0f} deg elevation"
        elif names is not None:
            text += "; no sun"
        return text

    # -- per-part materials --------------------------------------------------------------------
    def _remember_loaded_materials(self) -> None:
        self._loaded_materials = [m for _, m in self.parts()]
        self._type_memory = {}
        self.selected_part = min(self.selected_part, max(len(self._loaded_materials) - 1, 0))

    def parts(self) -> list[tuple[str, Any]]:
        """``[(part name, Material), ...]`` of the scene, in draw order (empty when the backend
        has no per-part materials)."""
        fn = getattr(self.backend, "part_materials", None)
        return list(fn()) if fn is not None else []

    def _part(self, index: int) -> tuple[int, str, Any]:
        parts = self.parts()
        if not parts:
            raise InputError("this scene has no parts whose materials can be edited")
        try:
            i = int(index)
        except (TypeError, ValueError):
            raise InputError(f"part must be an index, got {index!r}") from None
        if not 0 <= i < len(parts):
            raise InputError(f"no part {i}; the scene has {len(parts)} (0 … {len(parts) - 1})")
        return i, parts[i][0], parts[i][1]

    def select_part(self, index: int) -> None:
        """Choose the part the material controls edit."""
        self.selected_part = self._part(index)[0]

    def _apply_material(self, index: int, material) -> None:
        self.backend.set_part_material(index, material)  # raises and leaves the part on failure
        self._type_memory[(index, material.type)] = material
        self._changed()

    def set_part_material(self, index: int, kind: str | None = None, **params) -> None:
        """Give part ``index`` a material of type ``kind`` (default: its current type) with
        ``params`` (``albedo``, ``f0``, ``tint`` as 3 numbers; ``ior``, ``roughness``) changed,
        each clamped to :data:`MATERIAL_PARAM_RANGES`; applied at once (the next frame shows it).

        Parameters not given come from the part's current material when the type stays, else
        from the last parameters this part had with that type, else from the type's defaults
        (:func:`relightviewer.scene.default_material`).  Raises :class:`InputError` for an
        unknown type or parameter, or a value that is not a finite number.
        """
        from relightviewer.scene import MATERIAL_TYPES, Material, default_material

        i, name, current = self._part(index)
        kind = current.type if kind is None else kind
        if kind not in MATERIAL_TYPES:
            raise InputError(f"material type must be one of {', '.join(MATERIAL_TYPES)}; got {kind!r}")
        unknown = set(params) - set(MATERIAL_PARAM_RANGES)
        if unknown:
            raise InputError(f"unknown material parameter(s) {sorted(unknown)}; use {', '.join(MATERIAL_PARAM_RANGES)}")
        if kind == current.type:
            base = current
        else:
            base = self._type_memory.get((i, kind)) or default_material(kind)
        values = {k: getattr(base, k) for k in MATERIAL_PARAM_RANGES}
        for key, value in params.items():
            lo, hi = MATERIAL_PARAM_RANGES[key]
            if key in ("albedo", "f0", "tint"):
                try:
                    v = tuple(value)
                except TypeError:
                    v = (value,) * 3
                if len(v) != 3:
                    raise InputError(f"{key} needs 3 numbers (linear RGB), got {value!r}")
                values[key] = tuple(_clamp(c, lo, hi) for c in v)
            else:
                values[key] = _clamp(value, lo, hi)
        if kind == current.type and all(values[k] == getattr(current, k) for k in values):
            return
        # an edited part gets its own material, named after the part (what "Save scene" writes)
        try:
            material = Material(name, kind, **values)
        except ValueError as exc:
            raise InputError(f"part {name!r}: {exc}") from exc
        self._apply_material(i, material)

    def set_part_param(self, index: int, param: str, value) -> None:
        """One parameter of part ``index``'s material (the panel's sliders, the test hook)."""
        self.set_part_material(index, None, **{param: value})

    def set_part_type(self, index: int, kind: str) -> None:
        """Switch part ``index`` to another material type (see :meth:`set_part_material`)."""
        self.set_part_material(index, kind)

    def apply_preset(self, index: int, preset: str) -> None:
        """Give part ``index`` one of :data:`MATERIAL_PRESETS` (painted wood, glass, metals)."""
        if preset not in MATERIAL_PRESETS:
            raise InputError(f"no material preset {preset!r}; choose one of {', '.join(MATERIAL_PRESETS)}")
        kind, params = MATERIAL_PRESETS[preset]
        self.set_material(None)  # show the parts' own materials
        self.set_part_material(index, kind, **params)

    def reset_part_material(self, index: int) -> None:
        """Back to the material the part had when the scene was opened."""
        i, _, current = self._part(index)
        if i < len(self._loaded_materials) and self._loaded_materials[i] != current:
            self._apply_material(i, self._loaded_materials[i])

    def part_edited(self, index: int) -> bool:
        """Whether part ``index`` differs from the scene as opened."""
        parts = self.parts()
        return 0 <= index < len(parts) and index < len(self._loaded_materials) and \
            parts[index][1] != self._loaded_materials[index]  # fmt: skip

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
        snapshot_fn = getattr(self.backend, "scene_snapshot", None)
        scene = snapshot_fn() if snapshot_fn is not None else None
        if scene is None:
            raise InputError("there is no scene to save")
        target = Path(text).expanduser()
        check_save_folder(scene, target, overwrite)
        default = self.settings.probe if self.settings.probe in scene.probe_names() else None

        def work(progress):
            return save_scene(scene, target, default_probe=default, overwrite=overwrite, progress=progress)

        def done(job: Job) -> None:
            if self._job_ok(job):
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
        self._changed()

    def scroll(self, steps: float) -> None:
        """Mouse wheel over the view: positive steps zoom in."""
        if steps:
            self.camera.zoom(steps)
            self._changed()

    def reset_camera(self) -> None:
        self.camera.reset()
        self._changed()

    def set_view_size(self, width: int, height: int) -> None:
        size = (max(int(width), 1), max(int(height), 1))
        if size != self.view_size:
            self.view_size = size
            self._changed()

    def set_readout(self, cursor: tuple[float, float] | None, value) -> None:
        """The HDR value under the cursor (linear, before tone mapping); None when off the view."""
        self.cursor = cursor
        self.readout = None if value is None else tuple(float(v) for v in value)

    # -- screenshots ---------------------------------------------------------------------------
    def request_screenshot(self, path: str | Path | None = None, exr: bool | None = None) -> ScreenshotRequest:
        """Ask the window for a PNG of the shown (tone-mapped) view, and the linear HDR frame
        as an EXR beside it (same name, ``.exr``) when ``exr`` is set.

        Without ``path`` (the panel's button, F12) the panel's file name is used and numbered
        (``screenshot-2.png``, ...) rather than replacing an earlier screenshot.  Raises
        :class:`InputError` for a path that is not a ``.png`` and :class:`OutputError` for one
        that would overwrite an input or whose folder does not exist.
        """
        png = Path(self.screenshot_path if path is None else path).expanduser()
        want_exr = self.screenshot_exr if exr is None else bool(exr)
        if png.suffix.lower() != ".png":
            raise InputError(f"{png}: a screenshot is written as PNG; give a file name ending in .png")
        if not png.parent.exists():
            raise OutputError(f"{png}: the folder {png.parent} does not exist")
        if path is None:  # the button / F12: never replace an earlier shot, number the next one
            png = next_free_path(png, want_exr)
        request = ScreenshotRequest(png, png.with_suffix(".exr") if want_exr else None)
        outputs = [request.png] + ([request.exr] if request.exr else [])
        from relightviewer.imageio import check_outputs

        check_outputs(outputs, self.inputs)
        self.pending_screenshot = request
        return request

    def take_pending_screenshot(self) -> ScreenshotRequest | None:
        """The window calls this after drawing a frame; returns the request once."""
        request, self.pending_screenshot = self.pending_screenshot, None
        return request

    def save_screenshot(self, request: ScreenshotRequest, ldr, hdr=None) -> Job:
        """Write the frame the window read back, in a background job (EXR of a 1080p frame
        takes a moment).  ``ldr`` is ``(H, W, 3) uint8`` as shown, ``hdr`` ``(H, W, 3) float32``."""
        import numpy as np

        from relightviewer.imageio import write_image

        ldr = np.ascontiguousarray(ldr)
        if request.exr is not None and hdr is None:
            raise InputError("an EXR screenshot needs the HDR frame")

        def work(progress):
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
                self.info(f"screenshot written: {names}")
            else:
                self.error(job.error or "screenshot failed")

        return self.runner.submit(f"Screenshot {request.png.name}", work, on_done=done)

    # -- opening files -------------------------------------------------------------------------
    @staticmethod
    def _existing_file(path: str | Path, what: str, folder_ok: bool = False) -> Path:
        text = str(path).strip()
        if not text:
            raise InputError(f"give the path of the {what} to open")
        p = Path(text).expanduser()
        if not p.exists():
            raise InputError(f"{p}: no such file")
        if p.is_dir() and not folder_ok:
            raise InputError(f"{p}: is a folder, not a {what} file")
        return p

    def _open_job(self, what: str, p: Path, prepare, on_done, after: Job | None) -> Job:
        """Record ``p`` as an input and prepare it in the background job "Open {what} {name}":
        ``prepare(p, progress)``, then ``on_done(job)`` (after ``after`` was applied)."""
        self.inputs.append(p)
        return self.runner.submit(
            f"Open {what} {p.name}", lambda progress: prepare(p, progress), on_done=on_done, after=after
        )

    def open_probe(self, path: str | Path, after: Job | None = None) -> Job:
        """Load a probe file (any layout) in the background; when done it is added to the probe
        switch and selected.  ``after``: apply only once that job has been applied."""
        p = self._existing_file(path, "probe")
        return self._open_job("probe", p, self.backend.prepare_probe, self._apply_probe, after)

    def _apply_probe(self, job: Job) -> None:
        if not self._job_ok(job):
            return
        try:
            name = self.backend.add_probe(job.result)
        except RelightError as exc:
            self.error(str(exc))
            return
        if name not in self.probes:
            self.probes.append(name)
        self._blend_sources = {k: v for k, v in self._blend_sources.items() if name not in k}
        self.settings.probe = name
        self._changed()
        self.info(f"probe {name!r} loaded ({job.elapsed:.1f} s)")

    def open_model(self, path: str | Path, after: Job | None = None) -> Job:
        """Load a model (OBJ, glTF/GLB, PLY, or a scene folder/scene.json) in the background."""
        p = self._existing_file(path, "model", folder_ok=True)  # a scene folder is a model
        return self._open_job("model", p, self.backend.prepare_model, self._apply_model, after)

    def _apply_model(self, job: Job) -> None:
        if not self._job_ok(job):
            return
        try:
            self.backend.set_model(job.result)
        except RelightError as exc:
            self.error(str(exc))
            return
        self.probes = list(self.backend.probe_names())
        if self.settings.probe not in self.probes:
            current = getattr(self.backend, "current_probe", lambda: None)()
            self.settings.probe = current if current in self.probes else (self.probes[0] if self.probes else None)
        bounds = getattr(self.backend, "bounds", None)
        if bounds is not None:  # frame the new model; the reset button returns here
            self.camera.frame(*bounds())
        self.selected_part = 0
        self._remember_loaded_materials()
        self.day, self.hour, self.hour_shown, self.day_info = None, None, None, ""  # the new scene's day
        self._changed()
        self.info(f"model loaded ({job.elapsed:.1f} s)")

    def open_texture(self, path: str | Path, slot: str = "texture", after: Job | None = None) -> Job:
        """Replace one slot of the wall texture set (``texture``, ``radiance``, ``reflectance``)
        with an image file, in the background; the wall switch moves to that slot."""
        if slot not in TEXTURE_SLOTS:
            raise InputError(f"texture slot must be one of {', '.join(TEXTURE_SLOTS)}; got {slot!r}")
        p = self._existing_file(path, "texture")
        return self._open_job("texture", p, self.backend.prepare_texture, lambda job: self._apply_texture(job, slot),
                              after)  # fmt: skip

    def _apply_texture(self, job: Job, slot: str) -> None:
        if not self._job_ok(job):
            return
        try:
            self.backend.set_wall_texture(slot, job.result)
        except RelightError as exc:
            self.error(str(exc))
            return
        self.settings.wall_mode = slot
        self._changed()
        self.info(f"wall {slot} replaced ({job.elapsed:.1f} s)")

    def _job_ok(self, job: Job) -> bool:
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
        """Run an offline tool (:mod:`relightviewer.gui.tools`) in the background and load its
        result into the scene: a probe joins the probe switch, a wall map replaces its slot."""
        from relightviewer.gui import tools

        tool = tools.get_tool(key)
        params = tool.parse(values)  # raises InputError naming the bad field

        def work(progress):
            result = tool.run(params, progress)
            prepared = None
            if result.kind == "probe":
                prepared = self.backend.prepare_probe_array(result.name, result.image, progress,
                                                            diffuse=result.diffuse)  # fmt: skip
            elif result.kind.startswith("wall:"):
                prepared = self.backend.prepare_texture_array(result.image, progress)
            return result, prepared

        return self.runner.submit(tool.label, work, on_done=self._apply_tool)

    def _apply_tool(self, job: Job) -> None:
        if not self._job_ok(job):
            return
        result, prepared = job.result
        try:
            if result.kind == "probe":
                name = self.backend.add_probe(prepared)
                if name not in self.probes:
                    self.probes.append(name)
                self._blend_sources = {k: v for k, v in self._blend_sources.items() if name not in k}
                self.settings.probe = name
            elif result.kind.startswith("wall:"):
                slot = result.kind.split(":", 1)[1]
                self.backend.set_wall_texture(slot, prepared)
                self.settings.wall_mode = slot
        except RelightError as exc:
            self.error(str(exc))
            return
        if getattr(result, "source", None) is not None:
            self.last_reflectance = result.source
        self._changed()
        saved = f", saved to {result.saved}" if result.saved else ""
        self.info(f"{job.name}: done in {job.elapsed:.1f} s{saved}")

    # -- rectify wall photo (the corner picker) ------------------------------------------------
    def open_picker_file(self, path: str | Path) -> Job:
        """Read a photo (LDR codes / 255) or a radiance/reflectance map (HDR) in the background
        and show it in the *Rectify wall photo* window."""
        p = self._existing_file(path, "photo")

        def work(progress):
            from relightviewer.gui.corner_picker import CornerPicker
            from relightviewer.imageio import read_image_info

            progress(0.1, f"reading {p.name}")
            image, info = read_image_info(p)
            picker = CornerPicker(image, name=p.name, hdr=info["format"] != "ldr", source=p)
            progress(0.7, "preview")
            picker.make_preview()
            return picker

        self._picker_job = self.runner.submit(f"Open {p.name} to rectify", work, on_done=self._apply_picker)
        return self._picker_job

    def _apply_picker(self, job: Job) -> None:
        if not self._job_ok(job):
            return
        self.show_picker(job.result)

    def show_picker(self, picker) -> None:
        """Open the *Rectify wall photo* window on a :class:`~relightviewer.gui.corner_picker.CornerPicker`
        (its view is fitted to the canvas on the first frame)."""
        picker.fit()
        picker.needs_fit = True
        self.picker = picker

    def open_picker_reflectance(self) -> Job:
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

        self._picker_job = self.runner.submit("Open the reflectance map to rectify", work,
                                              on_done=self._apply_picker)  # fmt: skip
        return self._picker_job

    def close_picker(self) -> None:
        self.picker = None

    def rectify_picked(self) -> Job:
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
        if slot not in (*TEXTURE_SLOTS, "none"):
            raise InputError(f"Rectify wall photo: load as one of {', '.join(TEXTURE_SLOTS)} or none; got {slot!r}")
        out = Path(picker.save_path).expanduser() if str(picker.save_path).strip() else None
        if slot == "none" and out is None:
            raise InputError("Rectify wall photo: give a file to save to, or a wall slot to load the result into")
        if out is not None:
            from relightviewer.imageio import check_outputs

            if not out.parent.is_dir():
                raise InputError(f"Rectify wall photo: {out}: the folder {out.parent} does not exist")
            check_outputs([out], [q for q in (picker.source, *self.inputs) if q is not None])
        picker.linear_image()  # a bad encoding is a user error here, not in the worker
        name = picker.name

        def work(progress):
            from relightviewer.intrinsic.rectify import rectify

            texture = rectify(picker.linear_image(), corners, size, progress=lambda f, m="": progress(0.8 * f, m))
            if out is not None:
                from relightviewer.imageio import write_image

                progress(0.8, f"writing {out.name}")
                write_image(out, texture)
            prepared = None if slot == "none" else self.backend.prepare_texture_array(texture, progress)
            return texture, prepared

        def done(job: Job) -> None:
            if not self._job_ok(job):
                return
            texture, prepared = job.result
            if prepared is not None:
                try:
                    self.backend.set_wall_texture(slot, prepared)
                except RelightError as exc:
                    self.error(str(exc))
                    return
                self.settings.wall_mode = slot
                self._changed()
            h, w = texture.shape[:2]
            where = ([f"wall {slot}"] if prepared is not None else []) + ([str(out)] if out is not None else [])
            self.info(f"{name} rectified to {w}x{h} ({job.elapsed:.1f} s): {', '.join(where)}")

        return self.runner.submit(f"Rectify {name}", work, on_done=done)

    def picker_to_reflectance_tool(self) -> Dialog:
        """Open *Compute reflectance map* with the picked corners (and size) filled in."""
        picker = self.picker
        if picker is None or picker.problem() is not None:
            raise InputError(f"Rectify wall photo: {picker.problem() if picker else 'no image open'}")
        dialog = self.open_dialog("tool:reflectance")
        dialog.fields["corners"] = picker.corners_text()
        w, h = picker.output_size()
        dialog.fields["size"] = f"{w}x{h}"
        return dialog

    def tool_availability(self) -> dict[str, tuple[bool, str]]:
        """``{tool key: (available, reason)}``, re-checked at most every 5 s (the Tools menu)."""
        from relightviewer.gui import tools

        now = time.monotonic()
        if self._tool_availability is None or now - self._tool_availability[0] > 5.0:
            self._tool_availability = (now, tools.available_tools())
        return self._tool_availability[1]

    # -- dialogs ---------------------------------------------------------------------------------
    def open_dialog(self, kind: str) -> Dialog:
        """Open the dialog for a File or Tools menu entry (its fields start from defaults)."""
        if kind == "open_probe":
            self.dialog = Dialog(kind, "Open probe", {"path": ""})
        elif kind == "open_model":
            self.dialog = Dialog(kind, "Open model", {"path": ""})
        elif kind == "open_texture":
            self.dialog = Dialog(kind, "Open wall texture", {"path": "", "slot": "texture"})
        elif kind == "screenshot":
            self.dialog = Dialog(kind, "Screenshot", {"path": self.screenshot_path, "exr": self.screenshot_exr})
        elif kind == "save_scene":
            self.dialog = Dialog(kind, "Save scene as", {"path": str(self.default_save_folder()), "overwrite": False})
        elif kind.startswith("tool:"):
            from relightviewer.gui import tools

            tool = tools.get_tool(kind.split(":", 1)[1])
            self.dialog = Dialog(kind, tool.label, {**tool.defaults(), **self._tool_values.get(tool.key, {})})
        elif kind == "rectify":
            self.dialog = Dialog(kind, "Rectify wall photo", {"path": "", "source": "file"})
        else:
            raise InputError(f"unknown dialog {kind!r}")
        return self.dialog

    def submit_dialog(self) -> bool:
        """Act on the open dialog; on a user error the message stays in the dialog (and it stays
        open).  Returns True when the dialog closed."""
        dialog = self.dialog
        if dialog is None:
            return False
        f = dialog.fields
        try:
            if dialog.kind == "open_probe":
                self.open_probe(f["path"])
            elif dialog.kind == "open_model":
                self.open_model(f["path"])
            elif dialog.kind == "open_texture":
                self.open_texture(f["path"], f.get("slot", "texture"))
            elif dialog.kind == "screenshot":
                self.request_screenshot(f["path"], bool(f["exr"]))
                self.screenshot_path, self.screenshot_exr = str(f["path"]), bool(f["exr"])
            elif dialog.kind == "save_scene":
                self.save_scene_as(f["path"], bool(f.get("overwrite", False)))
            elif dialog.kind.startswith("tool:"):
                key = dialog.kind.split(":", 1)[1]
                self.run_tool(key, f)
                self._tool_values[key] = dict(f)  # the next time it opens with these inputs
            elif dialog.kind == "rectify":
                if f.get("source") == "reflectance map":
                    self.open_picker_reflectance()
                else:
                    self.open_picker_file(f["path"])
        except RelightError as exc:
            dialog.error = str(exc)
            return False
        self.dialog = None
        return True

    def close_dialog(self) -> None:
        self.dialog = None

    # -- per frame -----------------------------------------------------------------------------
    def poll(self) -> list[Job]:
        """Apply finished jobs (main thread, once a frame); start looking for a new probe's sun."""
        handed = self.runner.poll()
        self._check_sun()
        return handed

    @property
    def jobs(self) -> list[Job]:
        return self.runner.active

    def loading_jobs(self) -> list[Job]:
        """Running jobs that change what is shown (all but the sun look-ups, which only enable
        the sun-shadows checkbox while shadows are off)."""
        sun = set(map(id, self._sun_jobs.values())) if not self.settings.sun_shadows else set()
        return [j for j in self.runner.active if id(j) not in sun]

    def request_quit(self) -> None:
        self.runner.cancel_all()
        self.quit_requested = True

    def snapshot(self) -> dict:
        """The state as plain data (the test-script hook writes it to a JSON report)."""
        return {
            "settings": self.settings.to_dict(),
            "camera": {
                "azimuth": self.camera.azimuth,
                "elevation": self.camera.elevation,
                "distance": self.camera.distance,
                "target": [float(t) for t in self.camera.target],
            },
            "probes": list(self.probes),
            "messages": [(m.level, m.text) for m in self.messages],
            "readout": self.readout,
            "cursor": self.cursor,
            "view_size": list(self.view_size),
            "jobs": [j.name for j in self.jobs],
            "revision": self.revision,
            "parts": [{"name": n, "type": m.type, "albedo": list(m.albedo), "f0": list(m.f0), "ior": m.ior,
                       "tint": list(m.tint), "roughness": m.roughness} for n, m in self.parts()],
            "selected_part": self.selected_part,
            "blend": list(self.blend) if self.blend else None,
            "hour": self.hour,
            "hour_shown": self.hour_shown,
            "day_info": self.day_info,
            "auto_exposure_pending": self.auto_exposure_pending,
            "auto_exposure_info": self.auto_exposure_info,
            "sun_available": self.sun_available(),
            "picker": None if self.picker is None else {
                "name": self.picker.name, "corners": [list(c) for c in self.picker.corners],
                "zoom": self.picker.zoom, "pan": list(self.picker.pan), "problem": self.picker.problem(),
            },
        }
