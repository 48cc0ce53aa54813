"""The lighting panel's logic: probe switch, opening probes, blend, time of day, sun shadows (GL-free).

:class:`LightingControls` turns what the user did in the lighting part of the panel
(:mod:`relightviewer.gui.lighting_panel`) into calls of the one lighting state, the backend's
:class:`~relightviewer.lighting.session.LightingSession`; the CPU work a call needs (reading and
converting a probe, the scene's day of probes, splitting a probe's sun) runs in background jobs
through the :class:`~relightviewer.gui.state.AppState`'s runner, and the result is handed to the
session on the main thread.  Nothing here keeps lighting state of its own beyond what the panel
shows (the hour asked for, the line describing it); a lighting feature is a session method plus
its control here and its widget in the panel.
"""

from __future__ import annotations

import math
import queue
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from relightviewer.errors import InputError, RelightError
from relightviewer.gui.jobs import Job
from relightviewer.gui.place_controls import PlaceControls
from relightviewer.lighting.occlusion import default_refine_levels
from relightviewer.lighting.session import BLEND, TIME_OF_DAY
from relightviewer.progress import sub_range

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["LightingControls", "BLEND_PROBE", "TIME_PROBE"]

#: Names of the derived probes in the probe switch (the session's).
BLEND_PROBE = BLEND
TIME_PROBE = TIME_OF_DAY


def _clamp(value: float, lo: float, hi: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"not a finite number: {value!r}")
    return min(max(value, lo), hi)


class LightingControls:
    """The lighting controls of one :class:`~relightviewer.gui.state.AppState`."""

    def __init__(self, app: AppState) -> None:
        self.app = app
        #: the hour asked for and the one shown, and what the panel says about it
        self.hour: float | None = None
        self.hour_shown: float | None = None
        self.day_info: str = ""
        #: the slider by clock time at a place (off: local solar time)
        self.place = PlaceControls(self)
        self._day_job: Job | None = None
        self._blend_job: Job | None = None
        self._wanted_blend: tuple[str, str, float] | None = None
        #: sun look-ups running, by probe name, and the names whose look-up failed
        self._sun_jobs: dict[str, Job] = {}
        self._sun_failed: set[str] = set()
        #: the scene whose occlusion was asked for, and its job (the coarse one, then the refined one)
        self._occlusion_scene = None
        #: refinement levels of the second occlusion job (0: the coarse occlusion only)
        self.refine_occlusion: int = default_refine_levels()
        self._occlusion_job: Job | None = None
        #: quick stand-ins of probes being opened, handed over by their workers
        self._previews: queue.SimpleQueue = queue.SimpleQueue()

    @property
    def session(self):
        return self.app.backend.lighting

    # -- the probe switch ----------------------------------------------------------------------
    @property
    def probes(self) -> list[str]:
        """The probe switch's entries (the session's probe names)."""
        return self.session.probe_names()

    def model_lines(self) -> tuple[str, str]:
        """What lit the last frame: a short line for the panel and the full one for its tooltip
        (:meth:`~relightviewer.lighting.session.FrameLighting.summary` / ``describe``)."""
        frame = self.session.last_frame
        if frame is None:
            return "", ""
        return frame.summary(), frame.describe()

    def sync(self) -> None:
        """Show the session's current lighting in the probe switch."""
        self.app.settings.probe = self.session.current

    def select_probe(self, name: str) -> Job | None:
        """Light with ``name``; a scene probe not loaded yet is prepared in a background job
        (returned) and selected when it is ready."""
        if name not in self.probes:
            raise InputError(f"no probe named {name!r}; loaded: {', '.join(self.probes) or 'none'}")
        if not self.session.is_ready(name):
            return self.app.runner.submit(f"Load probe {name}",
                                          lambda progress: self.session.prepare_source(name, progress),
                                          on_done=self._apply_probe)  # fmt: skip
        if self.app.settings.probe != name or self.session.current != name:
            self.session.select(name)
            self.sync()
            self.app.changed()
        return None

    def open_probe(self, path: Path, after: Job | None = None) -> Job:
        """Load a probe file (any layout) in the background; added to the switch and selected.

        A large lat-long is first shown as a quick stand-in (the worker hands it over before the
        full preparation; :meth:`poll` shows it) unless the full probe is applied first or the
        load waits for ``after``."""
        applied = {"full": False, "t0": time.monotonic()}

        def prepare(p: Path, progress):
            hand_over = None if after is not None else (lambda prepared: self._previews.put((applied, prepared)))
            return self.session.prepare_file(p, progress, preview=hand_over)

        def done(job: Job) -> None:
            applied["full"] = True
            self._apply_probe(job)

        return self.app.open_job("probe", path, prepare, done, after)

    def _poll_previews(self) -> None:
        while not self._previews.empty():
            applied, prepared = self._previews.get()
            if not applied["full"]:  # the full probe not shown yet: light with the stand-in meanwhile
                name = self.add_prepared(prepared)
                self.app.info(f"probe {name!r} lit by a quick stand-in ({time.monotonic() - applied['t0']:.1f} s); "
                              "the full probe follows")  # fmt: skip

    def prepare_array(self, name: str, image, progress, diffuse=None):
        """CPU part of adding a tool's probe (worker): ``diffuse``, its irradiance map, lights."""
        return self.session.prepare_probe(name, image, diffuse=diffuse, progress=progress)

    def add_prepared(self, prepared) -> str:
        """Add a prepared probe (main thread) and show it."""
        name = self.session.add_probe(prepared)
        self.sync()
        self.app.changed()
        return name

    def _apply_probe(self, job: Job) -> None:
        if not self.app.job_ok(job):
            return
        try:
            name = self.add_prepared(job.result)
        except RelightError as exc:
            self.app.error(str(exc))
            return
        self.app.info(f"probe {name!r} loaded ({job.elapsed:.1f} s)")

    # -- blend -----------------------------------------------------------------------------------
    @property
    def blend(self) -> tuple[str, str, float] | None:
        """``(a, b, weight)`` of the blend asked for last (or set in the session)."""
        return self._wanted_blend or self.session.blend

    def source_probes(self) -> list[str]:
        return [p for p in self.probes if p not in (BLEND_PROBE, TIME_PROBE)]

    def set_blend(self, a: str, b: str, weight: float) -> Job | None:
        """Light with ``(1 − weight)·A + weight·B``, shown as :data:`BLEND_PROBE` (mixed on the GPU,
        the diffuse light blended by linearity).  Probes not loaded yet are prepared in a background
        job (returned) first; after that a weight change is applied at once."""
        from relightviewer.lighting.blend import check_weight

        sources = self.source_probes()
        for name in (a, b):
            if name not in sources:
                raise InputError(f"no probe named {name!r} to blend; loaded: {', '.join(sources) or 'none'}")
        self._wanted_blend = (a, b, float(check_weight(weight)))
        missing = [n for n in (a, b) if not self.session.is_ready(n)]
        if not missing:
            self._show_blend()
            return None
        if self._blend_job is not None and self._blend_job.state == "running":
            return self._blend_job  # it applies the latest blend when done

        def work(progress):
            return [self.session.prepare_source(n, sub_range(progress, k / len(missing), (k + 1) / len(missing)))
                    for k, n in enumerate(missing)]  # fmt: skip

        def done(job: Job) -> None:
            self._blend_job = None
            if not self.app.job_ok(job):
                return
            for prepared in job.result:
                if not self.session.is_ready(prepared.name):
                    self.session.add_probe(prepared, select=False)
            if self._wanted_blend is not None:
                self.set_blend(*self._wanted_blend)

        self._blend_job = self.app.runner.submit(f"Blend {a} + {b}", work, on_done=done)
        return self._blend_job

    def _show_blend(self) -> None:
        try:
            self.session.set_blend(*self._wanted_blend)
        except RelightError as exc:
            self.app.error(str(exc))
            return
        self._wanted_blend = None
        self.sync()
        self.app.changed()

    # -- time of day ----------------------------------------------------------------------------
    def time_range(self) -> tuple[float, float] | None:
        """``(first, last)`` capture hour of the scene's timed probes, or None (no slider)."""
        times = sorted(self.session.probe_times().values())
        return (times[0], times[-1]) if len(times) >= 2 else None

    def set_hour(self, hour: float) -> Job | None:
        """Light with the scene's day of probes at ``hour``, shown as :data:`TIME_PROBE`: the
        neighbouring probes cross-faded and the one sun moved along its path.  The day is
        prepared in a background job on first use (returned); after that a step is a uniform
        update (~0.1 ms)."""
        span = self.time_range()
        if span is None:
            raise InputError("this scene has no probes with capture times (\"time\" in scene.json)")
        self.hour = _clamp(hour, *span)
        if self.session.day is not None:
            self._show_hour()
            return None
        if self._day_job is None:
            scene = self.app.backend.scene

            def done(job: Job) -> None:
                self._day_job = None
                if not self.app.job_ok(job):
                    return
                try:
                    self.session.set_time_of_day(job.result)
                except RelightError as exc:
                    self.app.error(str(exc))
                    return
                self._show_hour()

            self._day_job = self.app.runner.submit(
                "Load time of day", lambda progress: self.session.prepare_time_of_day(scene, progress), on_done=done)
        return self._day_job

    def _show_hour(self) -> None:
        hour = self.hour
        try:
            state = self.place.show(hour) if self.place.active else self.session.set_hour(hour)
        except RelightError as exc:
            self.app.error(str(exc))
            return
        self.hour_shown = hour
        self.day_info = self.place.line(self._describe(state))
        self.sync()
        self.app.changed()

    def _describe(self, state) -> str:
        names = self.session.day.names
        if state.lower == state.upper:
            text = f"probe {names[state.lower]}"
        else:
            text = f"{names[state.lower]} -> {names[state.upper]} ({state.weight:.2f})"
        if state.sun is not None:
            elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(state.sun.direction[1])))))
            return text + f"; sun at {elevation:.0f} deg elevation"
        return text + "; no sun"

    def scene_changed(self) -> None:
        """A new model was opened: its day of probes is another one."""
        self.hour = self.hour_shown = None
        self.day_info = ""
        self._sun_failed = set()
        self.sync()

    # -- sun shadows ----------------------------------------------------------------------------
    def sun_available(self) -> bool | None:
        """Whether the current lighting has a detected sun (True / False), None while a worker is
        still looking (:meth:`poll` starts it for each new probe)."""
        return self.session.sun_status(self.app.settings.probe)

    def set_sun_shadows(self, on: bool) -> None:
        """Light with the probe's sun as a directional light with a shadow map
        (``RenderSettings.sun_shadows``); refused for a probe with no detected sun."""
        on = bool(on)
        if on and self.sun_available() is False:
            raise InputError(f"probe {self.app.settings.probe!r} has no detected sun, so there are no sun shadows")
        if on != self.app.settings.sun_shadows:
            self.app.settings.sun_shadows = on
            self.app.changed()

    def poll(self) -> None:
        """Look for the current lighting's sun in a worker once per probe (the checkbox's state and
        the split the shadowed frame lights with), so the main thread never splits a probe; and
        compute the model's occlusion of its environment once per scene shown, also in a worker
        (the frames until then are lit unoccluded): the coarse one first, then the refined one
        near silhouettes in a second job, its share tables built there, swapped in when ready."""
        self._poll_occlusion()
        self._poll_previews()
        name = self.app.settings.probe
        if name is None or name not in self.probes or not self.session.is_ready(name):
            return
        for source in self.session.sun_pending(name):
            self._find_sun(source)

    def _find_sun(self, name: str) -> None:
        if name in self._sun_jobs or name in self._sun_failed:
            return

        def done(job: Job) -> None:
            self._sun_jobs.pop(name, None)
            if not self.app.job_ok(job):
                self._sun_failed.add(name)  # not again for this name (the message says why)
                return
            if self.session.set_sun_split(job.result):
                self.app.changed()
            elif self.app.settings.sun_shadows and self.sun_available() is False:
                self.app.changed()

        self._sun_jobs[name] = self.app.runner.submit(
            f"Find the sun in {name}", lambda progress: self.session.prepare_sun_split(name, progress), on_done=done)

    def _poll_occlusion(self) -> None:
        scene = self.app.backend.scene
        if not self.app.settings.occlusion or scene is None or scene is self._occlusion_scene:
            return
        if self._occlusion_job is not None:
            return  # the scene changed while one ran: the next poll after it asks again
        self._occlusion_scene = scene
        self._occlusion_job = self._occlusion(scene, 0)

    def _occlusion(self, scene, levels: int) -> Job:
        """The occlusion job: coarse (``levels`` 0, shown first), then, once that is drawn and
        while the scene is the same, the refined one (:attr:`refine_occlusion` levels) swapped in."""

        def done(job: Job) -> None:
            self._occlusion_job = None
            if not (self.app.job_ok(job) and self.app.backend.set_occlusion(job.result)):
                return
            self.app.changed()
            if not levels and self.refine_occlusion and self.app.settings.occlusion and scene is self.app.backend.scene:
                self._occlusion_job = self._occlusion(scene, self.refine_occlusion)

        what = "Occlusion of the sky by the model" if not levels else "Refining the occlusion near silhouettes"
        def work(progress):
            return self.app.backend.prepare_occlusion(scene, progress, levels)

        return self.app.runner.submit(what, work, on_done=done)

    def sun_jobs(self) -> list[Job]:
        return list(self._sun_jobs.values())

    def snapshot(self) -> dict[str, Any]:
        return {"blend": list(self.blend) if self.blend else None, "hour": self.hour, "hour_shown": self.hour_shown,
                "day_info": self.day_info, "sun_available": self.sun_available(),
                "place": self.place.snapshot()}  # fmt: skip
