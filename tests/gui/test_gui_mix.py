"""Probe blend and time-of-day controls in the app state, without a window (a real lighting session)."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fakes import FakeBackend, settle, small_scene, write_probe

from relightviewer.errors import InputError
from relightviewer.gui.state import BLEND_PROBE, TIME_PROBE, AppState
from relightviewer.render.settings import RenderSettings


@pytest.fixture
def state():
    return AppState(FakeBackend())


def _draw(state):
    """What the window does each frame: the lighting the backend draws."""
    return state.backend.render(state.camera, state.settings, 4, 4, None)


def test_blend_prepares_once_then_follows_the_weight(state):
    job = state.lighting.set_blend("noon", "overcast", 0.25)
    assert job is not None  # "overcast" is a scene probe not read yet: prepared in the background
    settle(state)
    assert state.settings.probe == BLEND_PROBE and BLEND_PROBE in state.probes
    frame = _draw(state)
    assert frame.probes == ("noon", "overcast") and frame.weight == 0.25
    rev, prepared = state.revision, list(state.backend.lighting.prepared)
    assert state.lighting.set_blend("noon", "overcast", 0.8) is None  # now at once, no job
    assert _draw(state).weight == 0.8 and state.revision > rev
    assert state.backend.lighting.prepared == prepared  # nothing read or converted again
    assert state.snapshot()["blend"] == ["noon", "overcast", 0.8]
    assert state.probes.count(BLEND_PROBE) == 1


def test_blend_sh_is_the_blend_of_the_probes_sh(state):
    settle(state)
    state.lighting.set_blend("noon", "overcast", 0.3)
    settle(state)
    session = state.backend.lighting
    a, b = session.cpu_probe("noon").irradiance_sh, session.cpu_probe("overcast").irradiance_sh
    np.testing.assert_allclose(_draw(state).irradiance_sh, 0.7 * a + 0.3 * b, rtol=1e-6)


def test_blend_rejects_bad_input(state):
    with pytest.raises(InputError, match="no probe named 'dusk'"):
        state.lighting.set_blend("noon", "dusk", 0.5)
    for bad in (1.5, -0.1, float("nan"), "half"):
        with pytest.raises(InputError, match="weight"):
            state.lighting.set_blend("noon", "overcast", bad)
    settle(state)
    assert state.settings.probe == "noon" and state.backend.lighting.blend is None


def test_blend_of_a_reopened_probe_uses_the_new_probe(state, tmp_path):
    state.lighting.set_blend("noon", "overcast", 0.5)
    settle(state)
    before = _draw(state).environment.key
    state.open_probe(write_probe(tmp_path / "noon.hdr", 3.0))  # a new probe under the same name
    settle(state)
    assert state.settings.probe == "noon"
    state.lighting.set_blend("noon", "overcast", 0.5)
    frame = _draw(state)
    assert frame.environment.key != before and frame.environment.key[0] == "noon"


def test_time_of_day_loads_the_day_then_shows_the_hour(state):
    assert state.lighting.time_range() == (12.0, 15.0)
    job = state.lighting.set_hour(13.5)
    assert job is not None  # the day is prepared once, in the background
    settle(state)
    assert state.settings.probe == TIME_PROBE and state.lighting.hour_shown == 13.5
    assert "noon -> overcast (0.50)" in state.lighting.day_info
    frame = _draw(state)
    assert frame.probes == ("time of day 0", "time of day 1") and frame.weight == pytest.approx(0.5)
    assert state.lighting.set_hour(99) is None  # clamped into the captured range; a step is at once
    assert state.lighting.hour_shown == 15.0


def test_time_slider_while_the_day_loads_shows_the_latest_hour(state):
    state.backend.gate = threading.Event()  # holds the scene probes' reading
    state.lighting.set_hour(13.0)
    for h in (13.2, 13.4, 13.6):  # the slider moves while the day is being prepared
        assert state.lighting.set_hour(h) is not None
    state.backend.gate.set()
    settle(state)
    assert state.lighting.hour_shown == 13.6
    assert len(state.runner.active) == 0


def test_no_timed_probes_no_slider():
    scene = small_scene()
    scene.probes[1].time = None
    state = AppState(FakeBackend(scene))
    assert state.lighting.time_range() is None
    with pytest.raises(InputError, match="capture times"):
        state.lighting.set_hour(12.0)


def test_new_model_forgets_the_day(state, tmp_path):
    from relightviewer.scene.saving import save_scene

    state.lighting.set_hour(13.0)
    settle(state)
    assert state.backend.lighting.day is not None
    other = small_scene()
    other.probes[0].name, other.probes[1].name, other.default_probe = "dawn", "dusk", "dawn"
    folder = save_scene(other, tmp_path / "other").parent
    state.open_model(folder)
    settle(state)
    assert state.backend.lighting.day is None and state.lighting.hour_shown is None
    assert state.settings.probe == "dawn" and TIME_PROBE not in state.probes


def test_sun_shadows_wait_for_the_worker_split(state):
    """With sun shadows on, the frame is lit unshadowed until a worker has looked for the sun."""
    state.settings = RenderSettings(sun_shadows=True, probe="noon")
    frame = _draw(state)
    assert frame.pending_sun == ("noon",) and not frame.shadows
    state.backend.gate = threading.Event()
    state.poll()  # starts "Find the sun in noon"
    assert [j.name for j in state.runner.active] == ["Find the sun in noon"]
    assert _draw(state).pending_sun == ("noon",)  # frames go on meanwhile, unshadowed
    state.backend.gate.set()
    settle(state)
    assert state.backend.lighting.sun_status("noon") is not None
    assert _draw(state).pending_sun == ()
    assert state.backend.lighting.stats["sun_splits"] == 1
