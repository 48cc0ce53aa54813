"""Probe blend and time-of-day sliders in the app state, without a window."""

from __future__ import annotations

import threading

import pytest
from test_gui_state import FakeBackend, finish

from relightviewer.errors import InputError
from relightviewer.gui.state import BLEND_PROBE, TIME_PROBE, AppState


@pytest.fixture
def state():
    return AppState(FakeBackend())


def settle(state):
    for _ in range(5):  # a finished job may start the next one (the latest hour)
        finish(state)
        state.poll()


def test_blend_prepares_once_then_follows_the_weight(state):
    job = state.set_blend("noon", "overcast", 0.25)
    assert job is not None  # the first use of a pair prepares both probes in the background
    settle(state)
    assert state.settings.probe == BLEND_PROBE and BLEND_PROBE in state.probes
    assert state.backend.blends == [("noon", "overcast", 0.25)]
    rev = state.revision
    assert state.set_blend("noon", "overcast", 0.8) is None  # now at once, no job
    assert state.backend.blends[-1] == ("noon", "overcast", 0.8) and state.revision > rev
    assert state.snapshot()["blend"] == ["noon", "overcast", 0.8]
    assert state.probes.count(BLEND_PROBE) == 1


def test_blend_rejects_bad_input(state):
    with pytest.raises(InputError, match="no probe named 'dusk'"):
        state.set_blend("noon", "dusk", 0.5)
    for bad in (1.5, -0.1, float("nan"), "half"):
        with pytest.raises(InputError, match="weight"):
            state.set_blend("noon", "overcast", bad)
    settle(state)
    assert state.settings.probe == "noon" and not state.backend.blends


def test_blend_of_a_reopened_probe_is_prepared_again(state, tmp_path):
    state.set_blend("noon", "overcast", 0.5)
    settle(state)
    (tmp_path / "noon.hdr").write_bytes(b"#?RADIANCE\n")
    state.open_probe(tmp_path / "noon.hdr")  # a new probe under the same name
    settle(state)
    assert state.set_blend("noon", "overcast", 0.5) is not None


def test_time_of_day_loads_the_day_then_shows_the_hour(state):
    assert state.time_range() == (12.0, 15.0)
    state.set_hour(13.5)
    settle(state)
    assert state.settings.probe == TIME_PROBE and state.hour_shown == 13.5
    assert "noon -> overcast (0.50)" in state.day_info
    state.set_hour(99)  # clamped into the captured range
    settle(state)
    assert state.hour_shown == 15.0


def test_time_slider_computes_only_the_latest_hour(state):
    state.set_hour(12.5)
    settle(state)
    state.backend.hours.clear()
    gate = threading.Event()
    state.backend.hour_gate = gate
    state.set_hour(13.0)
    for h in (13.2, 13.4, 13.6):  # the slider moves while 13.0 is being computed
        state.set_hour(h)
    gate.set()
    settle(state)
    assert state.backend.hours == [13.0, 13.6]
    assert state.hour_shown == 13.6


def test_no_timed_probes_no_slider(state):
    state.backend.times = {"noon": 12.0}
    assert state.time_range() is None
    with pytest.raises(InputError, match="capture times"):
        state.set_hour(12.0)


def test_new_model_forgets_the_day(state, tmp_path):
    state.set_hour(13.0)
    settle(state)
    assert state.day is not None
    obj = tmp_path / "m.obj"
    obj.write_text("v 0 0 0\n")
    state.open_model(obj)
    settle(state)
    assert state.day is None and state.hour_shown is None
