"""The time-of-day slider by clock time at a place, in the app state (a real lighting session)."""

from __future__ import annotations

import numpy as np
import pytest
from fakes import FakeBackend, settle, small_scene

from relightviewer.errors import InputError
from relightviewer.gui.state import TIME_PROBE, AppState
from relightviewer.lighting.clock import DEFAULT_PLACE
from relightviewer.scene import ProbeSource
from relightviewer.synth.sky import solar_direction
from relightviewer.synth.solar import sun_direction


def _sunny_day_scene():
    from tests.lighting.test_lighting_timeofday import sky_with_sun

    scene = small_scene()
    scene.probes = [ProbeSource(f"h{h:g}", image=sky_with_sun(32, solar_direction(h)), layout="latlong", time=h)
                    for h in (9.0, 12.0, 15.0)]  # fmt: skip
    scene.default_probe = "h9"
    return scene


@pytest.fixture
def state():
    return AppState(FakeBackend(_sunny_day_scene()))


def _sun(state):
    return state.backend.render(state.camera, state.settings, 4, 4, None).sun


def test_clock_time_at_a_place_lights_with_spa_sun(state):
    place = state.lighting.place
    assert not place.active and place.use(True) is None  # nothing shown yet: nothing to do
    lo, hi = place.clock_range()  # the probes' 9-15 h solar time as clock time (UTC-8 at 122 W)
    assert lo == pytest.approx(DEFAULT_PLACE.clock_hour(9.0)) and 9.2 < lo < 9.3 and 15.2 < hi < 15.3
    assert place.set_clock("10:15") is not None  # the day is prepared in the background once
    settle(state)
    assert state.settings.probe == TIME_PROBE
    p = DEFAULT_PLACE
    want = sun_direction(p.when(10.25), p.latitude, p.longitude)
    np.testing.assert_allclose(_sun(state).direction, want, atol=1e-9)
    assert state.lighting.hour_shown == pytest.approx(p.solar_hour(10.25))  # the probes at solar time
    assert state.lighting.day_info.startswith("10:15 at 36.99° N 122.06° W, 2026-03-21, UTC-08:00 = solar 10:00")
    # another place: the same clock time, SPA's sun there (at once: the day is loaded)
    assert place.set_place(latitude=60.0, longitude=10.0, utc_offset=1.0, north=90.0) is None
    q = place.place
    np.testing.assert_allclose(_sun(state).direction, sun_direction(q.when(10.25), 60.0, 10.0, north_deg=90.0),
                               atol=1e-9)  # fmt: skip
    assert state.lighting.snapshot()["place"]["place"]["latitude"] == 60.0
    # back to solar time: the slider's hour is kept, the sun is the probes' again
    solar = state.lighting.hour
    place.use(False)
    assert state.lighting.hour_shown == pytest.approx(solar) and not place.active
    assert not state.lighting.day_info.startswith("10:15")


def test_clock_slider_is_clamped_and_checked(state):
    place = state.lighting.place
    with pytest.raises(InputError, match="choose a place"):
        place.set_clock("10:00")
    place.use(True)
    place.set_clock("04:00")
    settle(state)
    assert place.clock == pytest.approx(place.clock_range()[0])  # held at the first probe
    with pytest.raises(InputError, match="clock time"):
        place.set_clock("25:61")
    with pytest.raises(InputError, match="latitude"):
        place.set_place(latitude=120)
    assert place.place.latitude == DEFAULT_PLACE.latitude  # a refused change changes nothing
