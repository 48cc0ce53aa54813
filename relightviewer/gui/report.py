"""The viewer's state as plain data: what the test-script hook (``view --script``) writes to its
JSON reports, so window tests can check the panel's values without reading pixels."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["state_report"]


def state_report(state: AppState) -> dict:
    """Settings, camera, probes, messages, readout, jobs, the open dialog, unsaved changes,
    materials, lighting, auto exposure and the corner picker of ``state``."""
    return {
        "settings": state.settings.to_dict(),
        "camera": {
            "azimuth": state.camera.azimuth,
            "elevation": state.camera.elevation,
            "distance": state.camera.distance,
            "target": [float(t) for t in state.camera.target],
        },
        "probes": list(state.probes),
        "messages": [(m.level, m.text) for m in state.messages],
        "readout": state.readout,
        "cursor": state.cursor,
        "view_size": list(state.view_size),
        "jobs": [j.name for j in state.jobs],
        "dialog": state.dialogs.snapshot(),
        "unsaved": state.unsaved_changes(),
        "show_shortcuts": state.show_shortcuts,
        "frame_ms": state.frame_ms,
        "quit_requested": state.quit_requested,
        "revision": state.revision,
        "parts": [{"name": n, "type": m.type, "albedo": list(m.albedo), "f0": list(m.f0), "ior": m.ior,
                   "tint": list(m.tint), "roughness": m.roughness} for n, m in state.materials.parts()],
        "selected_part": state.materials.selected_part,
        **state.lighting.snapshot(),
        "auto_exposure_pending": state.auto_exposure_pending,
        "auto_exposure_info": state.auto_exposure_info,
        "picker": None if state.picker is None else {
            "name": state.picker.name, "corners": [list(c) for c in state.picker.corners],
            "zoom": state.picker.zoom, "pan": list(state.picker.pan), "problem": state.picker.problem(),
        },
    }
