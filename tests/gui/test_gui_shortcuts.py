"""Camera presets, the shortcut overlay's table and the frame-time readout, without a window; every
shortcut the overlay lists is in ``view --help``."""

from __future__ import annotations

import subprocess
import sys

import pytest
from fakes import FakeBackend

from relightviewer.errors import InputError
from relightviewer.gui.jobs import JobRunner
from relightviewer.gui.state import CAMERA_PRESETS, SHORTCUTS, AppState


def test_presets_look_from_front_side_top_at_the_home_target():
    state = AppState(FakeBackend(), runner=JobRunner())
    home = state.camera.distance, list(state.camera.target)
    state.scroll(3)  # zoomed in and panned away: a preset goes back to the framed model
    state.camera.pan(40, 10)
    rev = state.revision
    state.camera_preset("side")
    assert (state.camera.azimuth, state.camera.elevation) == CAMERA_PRESETS["side"]
    assert (state.camera.distance, list(state.camera.target)) == home and state.revision == rev + 1
    state.camera_preset("top")
    assert state.camera.elevation == pytest.approx(89.0)
    eye = state.camera.eye() - state.camera.target
    assert eye[1] > 0.99 * state.camera.distance  # looking down
    state.camera_preset("front")
    eye = state.camera.eye() - state.camera.target
    assert eye[2] > 0.99 * state.camera.distance  # from +Z, looking along -Z
    with pytest.raises(InputError, match="front, side, top"):
        state.camera_preset("under")


def test_overlay_toggle_and_frame_time_do_not_count_as_redraws():
    state = AppState(FakeBackend(), runner=JobRunner())
    rev = state.revision
    state.toggle_shortcuts()
    state.set_frame_time(12.5)
    assert state.show_shortcuts and state.frame_ms == 12.5 and state.revision == rev
    state.toggle_shortcuts()
    assert not state.show_shortcuts


def test_every_shortcut_is_in_view_help():
    out = subprocess.run([sys.executable, "-m", "relightviewer", "view", "--help"], capture_output=True, text=True,
                         timeout=60).stdout  # fmt: skip
    for keys, _ in SHORTCUTS:
        if keys.startswith("double-click"):
            continue
        assert keys.split(" or ")[0].split("-drag")[0] in out, keys
