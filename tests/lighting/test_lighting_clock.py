"""The time of day by clock time at a place: SPA's solar time and sun over a day of probes."""

from __future__ import annotations

from datetime import date

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.lighting import TimeOfDay
from relightviewer.lighting.clock import DEFAULT_PLACE, Place, format_clock, parse_clock, state_at_clock
from relightviewer.synth.sky import solar_direction
from relightviewer.synth.solar import solar_position, sun_direction
from tests.lighting.test_lighting_timeofday import angle_deg, make_sun


@pytest.fixture(scope="module")
def day():
    sky = np.full((8, 16, 3), 0.5, np.float32)
    suns = [make_sun(solar_direction(h), [3.0, 3.0, 3.0]) for h in (9.0, 12.0, 15.0)]
    return TimeOfDay([sky, sky * 1.2, sky], [9.0, 12.0, 15.0], suns=suns, names=["nine", "noon", "three"])


def test_sun_direction_is_spa_at_the_clock_time(day):
    # Golden, Colorado (NREL's SPA example site), 17 October 2003, clock 12:30:30 MST
    place = Place(latitude=39.742476, longitude=-105.1786, utc_offset=-7, date="2003-10-17", north=20.0,
                  elevation=1830.14)  # fmt: skip
    clock = 12.0 + 30.5 / 60.0
    state, info = state_at_clock(day, place, clock)
    want = sun_direction("2003-10-17T12:30:30-07:00", 39.742476, -105.1786, 1830.14, north_deg=20.0)
    np.testing.assert_allclose(state.sun.direction, want, atol=1e-12)
    p = solar_position("2003-10-17T12:30:30-07:00", 39.742476, -105.1786, 1830.14)
    assert info["azimuth"] == pytest.approx(float(p.azimuth), abs=1e-9)
    assert info["elevation"] == pytest.approx(float(p.elevation), abs=1e-9)
    # solar time from SPA's hour angle: the probes are blended at it
    h = float(p.hour_angle)
    assert state.hour == pytest.approx(12.0 + (h - 360.0 if h > 180 else h) / 15.0, abs=1e-9)
    # the sun keeps the day's interpolated power
    np.testing.assert_allclose(state.sun.irradiance, day.at(state.hour).sun.irradiance)


def test_solar_time_follows_longitude_offset_and_equation_of_time():
    # on the zone's meridian the difference is the equation of time: +16.4 min on 3 November,
    # -14.2 min on 11 February (apparent minus mean)
    assert Place(latitude=0, longitude=0, utc_offset=0, date="2026-11-03").solar_hour(12.0) == pytest.approx(
        12.0 + 16.4 / 60, abs=0.5 / 60)  # fmt: skip
    assert Place(latitude=0, longitude=0, utc_offset=0, date="2026-02-11").solar_hour(12.0) == pytest.approx(
        12.0 - 14.2 / 60, abs=0.5 / 60)  # fmt: skip
    # 15 degrees of longitude west is one hour later in the sun
    a = Place(latitude=40, longitude=0, utc_offset=0, date="2026-06-21")
    b = a.replace(longitude=-15.0)
    assert a.solar_hour(12.0) - b.solar_hour(12.0) == pytest.approx(1.0, abs=1e-3)
    for place in (a, b, DEFAULT_PLACE):
        noon = place.clock_hour(12.0)
        assert place.solar_hour(noon) == pytest.approx(12.0, abs=1e-6)
        assert place.sun(noon)[1] == pytest.approx(180.0, abs=0.01)  # due south at solar noon


def test_default_place_is_the_default_scenes():
    # the default scene's probes: local solar time on 21 March at 36.99 N (a declination formula)
    p = DEFAULT_PLACE
    assert p.date == date(2026, 3, 21) and p.utc_offset == -8.0  # the meridian's standard time
    for hour in (9.0, 12.0, 15.0):
        assert angle_deg(p.sun(p.clock_hour(hour))[0], solar_direction(hour)) < 1.5


def test_below_the_horizon_there_is_no_sun(day):
    place = DEFAULT_PLACE
    state, info = state_at_clock(day, place, 5.0)  # before sunrise: the first probe, held
    assert info["elevation"] < 0 and state.sun is None and state.lower == 0


def test_clock_and_place_are_checked():
    assert parse_clock("14:30") == 14.5 and parse_clock("9") == 9.0 and format_clock(14.5) == "14:30"
    for bad in ("25:00", "12:75", "noon", "-1"):
        with pytest.raises(InputError, match="clock time"):
            parse_clock(bad)
    with pytest.raises(InputError, match="latitude"):
        Place(latitude=91)
    with pytest.raises(InputError, match="date"):
        Place(date="21/03/2026")
    with pytest.raises(InputError, match="UTC offset"):
        Place(utc_offset=15)
    assert Place(latitude=52.5, longitude=13.4).utc_offset == 1.0  # standard time of the meridian


def test_render_place_options_need_an_hour_and_are_checked(tmp_path, capsys):
    from relightviewer.cli import main

    out = tmp_path / "x.png"
    assert main(["render", "-o", str(out), "--lat", "40", "-q"]) == 2
    assert "add --hour" in capsys.readouterr().err
    assert main(["render", "-o", str(out), "--hour", "12", "--lat", "95", "-q"]) == 2
    assert "latitude must be between -90 and 90" in capsys.readouterr().err
    assert main(["render", "-o", str(out), "--hour", "12", "--utc-offset", "7", "-q"]) == 2
    assert "UTC offset" in capsys.readouterr().err
    assert not out.exists()
