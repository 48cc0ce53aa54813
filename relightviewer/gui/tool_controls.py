"""The Tools menu's logic: run an offline module in the background and load its result (GL-free).

The tools themselves (their fields, parsing and the task each runs) are
:mod:`relightviewer.gui.tools`; :class:`ToolControls` runs one in a job and hands the result to
the scene: a probe joins the probe switch (:class:`~relightviewer.gui.lighting_controls.LightingControls`),
a wall map replaces its slot.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from relightviewer.errors import RelightError
from relightviewer.gui.jobs import Job

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["ToolControls"]


class ToolControls:
    """The offline tools of one :class:`~relightviewer.gui.state.AppState`."""

    def __init__(self, app: AppState) -> None:
        self.app = app
        self._availability: tuple[float, dict] | None = None
        #: ``(job name, ResponseCurve)`` of the last merge that recovered one (or ``None``):
        #: :func:`relightviewer.gui.diagnostics.draw_response_curve` plots it
        self.last_response: tuple[str, object] | None = None

    def run(self, key: str, values: dict) -> Job:
        """Run an offline tool (:mod:`relightviewer.gui.tools`) in the background and load its
        result into the scene: a probe joins the probe switch, a wall map replaces its slot."""
        from relightviewer.gui import tools

        tool = tools.get_tool(key)
        params = tool.parse(values)  # raises InputError naming the bad field

        def work(progress):
            result = tool.run(params, progress)
            prepared = None
            if result.kind == "probe":
                prepared = self.app.lighting.prepare_array(result.name, result.image, progress, diffuse=result.diffuse)
            elif result.kind.startswith("wall:"):
                prepared = self.app.backend.prepare_texture_array(result.image, progress)
            return result, prepared

        return self.app.runner.submit(tool.label, work, on_done=self._apply)

    def _apply(self, job: Job) -> None:
        if not self.app.job_ok(job):
            return
        result, prepared = job.result
        try:
            if result.kind == "probe":
                self.app.lighting.add_prepared(prepared)
            elif result.kind.startswith("wall:"):
                slot = result.kind.split(":", 1)[1]
                self.app.backend.set_wall_texture(slot, prepared)
                self.app.settings.wall_mode = slot
        except RelightError as exc:
            self.app.error(str(exc))
            return
        if result.source is not None:
            self.app.rectify_window.last_reflectance = result.source
        if result.curve is not None:
            self.last_response = (job.name, result.curve)
        self.app.changed()
        saved = f", saved to {result.saved}" if result.saved else ""
        self.app.info(f"{job.name}: done in {job.elapsed:.1f} s{saved}")

    def availability(self) -> dict[str, tuple[bool, str]]:
        """``{tool key: (available, reason)}``, re-checked at most every 5 s (the Tools menu)."""
        from relightviewer.gui import tools

        now = time.monotonic()
        if self._availability is None or now - self._availability[0] > 5.0:
            self._availability = (now, tools.available_tools())
        return self._availability[1]
