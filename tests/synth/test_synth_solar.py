"""NREL SPA solar position (relightviewer.synth.solar) and ``relightviewer sky``."""

from __future__ import annotations

import json
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.errors import InputError
from relightviewer.synth.solar import (
    azimuth_elevation_to_direction,
    delta_t,
    julian_day,
    parse_time,
    photo_place_time,
    solar_position,
    sun_direction,
)

# Reda & Andreas (2004), Table A5.1: the paper's worked example.
PAPER = dict(when="2003-10-17T12:30:30-07:00", latitude=39.742476, longitude=-105.1786, elevation=1830.14,
             pressure=820.0, temperature=11.0, delta_t_s=67.0)


def test_paper_example():
    p = solar_position(PAPER["when"], PAPER["latitude"], PAPER["longitude"], PAPER["elevation"],
                       pressure=PAPER["pressure"], temperature=PAPER["temperature"], delta_t_s=PAPER["delta_t_s"])
    assert abs(float(p.zenith) - 50.11162) < 1e-5
    assert abs(float(p.azimuth) - 194.34024) < 1e-5
    # intermediate published values: topocentric declination and right ascension, equation of time
    assert abs(float(p.declination) - (-9.316179)) < 1e-5
    assert abs(float(p.right_ascension) - 202.22704) < 1e-4
    assert abs(float(p.equation_of_time) - 14.641503) < 1e-4
    assert abs(float(p.distance_au) - 0.9965422974) < 1e-8


@pytest.mark.parametrize("when,jd", [
    ("2000-01-01T12:00:00Z", 2451545.0), ("1999-01-01T00:00:00Z", 2451179.5), ("1987-01-27T00:00:00Z", 2446822.5),
    ("1987-06-19T12:00:00Z", 2446966.0), ("1988-01-27T00:00:00Z", 2447187.5), ("1988-06-19T12:00:00Z", 2447332.0),
    ("1900-01-01T00:00:00Z", 2415020.5), ("1600-01-01T00:00:00Z", 2305447.5), ("1600-12-31T00:00:00Z", 2305812.5),
])  # fmt: skip
def test_julian_days_of_the_paper(when, jd):
    """Reda & Andreas (2004), Table A4.1 (Gregorian dates)."""
    assert julian_day(parse_time(when).timestamp()) == pytest.approx(jd, abs=1e-9)


@pytest.mark.slow
def test_a_year_at_three_latitudes_against_pvlib():
    """Goal of issue #17: within 0.01° of SPA over a year at three latitudes (pvlib's spa.py is
    an independent implementation of the same paper; test reference only)."""
    spa = pytest.importorskip("pvlib.spa")
    t0 = datetime(2024, 1, 1, tzinfo=UTC).timestamp()
    t = t0 + np.arange(0, 366 * 86400, 5 * 3600 + 1217, dtype=np.float64)  # every ~5.3 h, all hours of day
    for lat, lon, elev in ((64.1466, -21.9426, 40.0), (1.3521, 103.8198, 15.0), (-45.8788, 170.5028, 100.0)):
        dt = float(delta_t(2024.5))
        mine = solar_position(t, lat, lon, elev, pressure=1000.0, temperature=10.0, delta_t_s=dt)
        ref = spa.solar_position(t, lat, lon, elev, 1000.0, 10.0, dt, 0.5667)
        d_az = (mine.azimuth - ref[4] + 180.0) % 360.0 - 180.0
        assert np.abs(mine.zenith - ref[0]).max() < 0.01
        assert np.abs(d_az).max() < 0.01
        assert np.abs(mine.zenith - ref[0]).max() < 1e-6  # in fact the same to rounding


def test_solstice_noon_elevation_and_night():
    """Independent of pvlib: the highest sun of the June solstice at 36.99° N is
    90° − 36.99° + 23.44° (plus ~0.005° refraction)."""
    day = datetime(2024, 6, 20, tzinfo=UTC).timestamp()
    t = day + np.arange(0, 86400, 30.0)
    p = solar_position(t, 36.99, -122.06)
    assert abs(p.elevation.max() - (90 - 36.99 + 23.44)) < 0.03
    noon = t[np.argmax(p.elevation)]  # local solar noon: 12:00 − lon/15 h − EoT ≈ 20:06 UTC
    expected = day + (12.0 + 122.06 / 15.0) * 3600.0 - float(np.interp(noon, t, p.equation_of_time)) * 60.0
    assert abs(noon - expected) < 60.0
    assert float(solar_position("2024-06-21T00:00:00-07:00", 36.99, -122.06).elevation) < -20.0


def test_refraction_lifts_the_sun_near_the_horizon_only():
    p = solar_position("2024-03-20T07:12:00-07:00", 36.99, -122.06)  # sunrise (DST)
    lift = float(p.elevation - p.apparent_elevation_no_refraction)
    assert abs(float(p.elevation)) < 0.5 and 0.4 < lift < 0.7  # about half a degree at the horizon
    p = solar_position("2024-03-20T07:00:00-07:00", 36.99, -122.06)  # well below: none
    assert float(p.elevation - p.apparent_elevation_no_refraction) == 0.0
    p = solar_position("2024-06-21T13:00:00-07:00", 36.99, -122.06)
    assert float(p.elevation - p.apparent_elevation_no_refraction) < 0.01


def test_directions_and_north():
    np.testing.assert_allclose(azimuth_elevation_to_direction(90.0, 0.0), [1.0, 0.0, 0.0], atol=1e-12)  # east +X
    np.testing.assert_allclose(azimuth_elevation_to_direction(0.0, 0.0), [0.0, 0.0, -1.0], atol=1e-12)  # north −Z
    np.testing.assert_allclose(azimuth_elevation_to_direction(180.0, 90.0), [0.0, 1.0, 0.0], atol=1e-12)
    # the probe's centre faces east: the sun in the east is then straight ahead (−Z)
    np.testing.assert_allclose(azimuth_elevation_to_direction(90.0, 0.0, north_deg=90.0), [0, 0, -1], atol=1e-12)
    d = sun_direction(PAPER["when"], PAPER["latitude"], PAPER["longitude"])
    assert d.shape == (3,) and abs(np.linalg.norm(d) - 1) < 1e-12 and d[1] > 0 and d[2] > 0  # south-ish, up


def test_times_and_places_refused_clearly():
    with pytest.raises(InputError, match="no UTC offset"):
        parse_time("2024-06-21T12:00:00")
    assert parse_time("2024-06-21T12:00:00", "+02:00").utcoffset() == timedelta(hours=2)
    assert parse_time("2024-06-21 10:00:00z") == datetime(2024, 6, 21, 10, tzinfo=UTC)
    with pytest.raises(InputError, match="ISO 8601"):
        parse_time("noon")
    with pytest.raises(InputError, match="latitude"):
        solar_position("2024-06-21T12:00:00Z", 91.0, 0.0)
    with pytest.raises(InputError, match="longitude"):
        solar_position("2024-06-21T12:00:00Z", 0.0, float("nan"))


def _photo(path, *, gps=True, offset="-07:00", gps_time=True):
    from PIL import Image
    from PIL.TiffImagePlugin import IFDRational as R

    exif = Image.Exif()
    if gps:
        g = exif.get_ifd(0x8825)
        g.update({1: "N", 2: (R(39), R(44), R(3291, 100)), 3: "W", 4: (R(105), R(10), R(4296, 100)),
                  5: 0, 6: R(183014, 100)})
        if gps_time:
            g.update({29: "2003:10:17", 7: (R(19), R(30), R(30))})
    sub = exif.get_ifd(0x8769)
    sub[36867] = "2003:10:17 12:30:30"
    if offset:
        sub[36881] = offset
    Image.new("RGB", (8, 8), (90, 100, 110)).save(path, exif=exif)
    return path


def test_photo_place_and_time(tmp_path):
    p = photo_place_time(_photo(tmp_path / "a.jpg"))
    assert p.latitude == pytest.approx(39.742475, abs=1e-6) and p.longitude == pytest.approx(-105.1786, abs=1e-6)
    assert p.elevation == pytest.approx(1830.14)
    assert p.when == datetime(2003, 10, 17, 19, 30, 30, tzinfo=UTC) and "OffsetTimeOriginal" in p.time_source
    q = photo_place_time(_photo(tmp_path / "b.jpg", offset=None))
    assert q.when == datetime(2003, 10, 17, 19, 30, 30, tzinfo=UTC) and "GPS" in q.time_source
    with pytest.raises(InputError, match="--utc-offset"):
        photo_place_time(_photo(tmp_path / "c.jpg", offset=None, gps_time=False))
    assert photo_place_time(tmp_path / "c.jpg", "-07:00").when == p.when
    with pytest.raises(InputError, match="no GPS"):
        photo_place_time(_photo(tmp_path / "d.jpg", gps=False))


def test_sky_cli_paper_example_and_probe(tmp_path, capsys):
    out, js = tmp_path / "sky.exr", tmp_path / "sun.json"
    assert main(["sky", "--lat", "39.742476", "--lon", "-105.1786", "--time", PAPER["when"], "--elevation",
                 "1830.14", "--pressure", "820", "--temperature", "11", "--size", "32", "-o", str(out),
                 "--json", str(js), "-q"]) == 0
    doc = json.loads(js.read_text())
    assert abs(doc["zenith_deg"] - 50.11162) < 2e-4 and abs(doc["azimuth_deg"] - 194.34024) < 2e-4  # default ΔT
    from relightviewer.imageio import read_image
    from relightviewer.probe.layouts import latlong_directions

    sky = read_image(out)
    assert sky.shape == (32, 64, 3) and sky[..., 1].max() > 1e3 * np.median(sky[..., 1])  # the sun
    y, x = np.unravel_index(np.argmax(sky[..., 1]), sky.shape[:2])
    assert np.degrees(np.arccos(latlong_directions(32)[y, x] @ doc["direction"])) < 5.0


def test_sky_cli_from_photo_and_errors(tmp_path, capsys):
    photo = _photo(tmp_path / "img.jpg")
    js = tmp_path / "sun.json"
    assert main(["sky", "--from-photo", str(photo), "--north", "90", "--json", str(js), "-q"]) == 0
    doc = json.loads(js.read_text())
    assert doc["time_utc"].startswith("2003-10-17T19:30:30") and "EXIF" in doc["source"]
    d = azimuth_elevation_to_direction(doc["azimuth_deg"], doc["elevation_deg"], 90.0)
    np.testing.assert_allclose(doc["direction"], d, atol=1e-12)
    capsys.readouterr()
    night = tmp_path / "night.exr"
    assert main(["sky", "--lat", "37", "--lon", "-122", "--time", "2024-06-21T23:30:00-07:00",
                 "-o", str(night)]) == 2
    assert "horizon" in capsys.readouterr().err and not night.exists()
    assert main(["sky", "--lat", "37", "--lon", "-122", "--time", "2024-06-21T12:00:00", "--json", str(js)]) == 2
    assert "UTC offset" in capsys.readouterr().err
    assert main(["sky", "--lat", "37", "--time", "2024-06-21T12:00:00Z"]) == 2
    assert "--lon" in capsys.readouterr().err
    assert main(["sky", "--from-photo", str(_photo(tmp_path / "nogps.jpg", gps=False))]) == 2
    assert "GPS" in capsys.readouterr().err
