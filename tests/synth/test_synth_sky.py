"""Sky physics: sun radiance and solid angle, sun/sky balance, model identities, errors."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.probe.layouts import latlong_directions, latlong_solid_angles
from relightviewer.synth.sky import (
    RADIANCE_UNIT,
    SUN_SOLID_ANGLE,
    CIEOvercastSky,
    PreethamSky,
    horizontal_illuminance,
    luminance,
    render_latlong,
    snap_to_latlong,
    solar_direction,
    sun_coverage,
)

HALF_MAX = 65504.0


def test_sun_solid_angle_is_the_real_one():
    # Mean solar semi-diameter 16' → 6.80e-5 sr.
    assert SUN_SOLID_ANGLE == pytest.approx(6.80e-5, rel=5e-3)


@pytest.mark.parametrize("hour", [8.0, 10.0, 12.0, 14.0, 16.0])
def test_sun_radiance_far_above_half_float(hour):
    sky = PreethamSky(sun=solar_direction(hour))
    assert luminance(sky.sun_radiance) > 1.5 * HALF_MAX


def test_noon_probe_keeps_the_sun_above_half_float_and_is_finite():
    sky = PreethamSky(sun=snap_to_latlong(solar_direction(12.0), 256))
    probe = render_latlong(sky, 256)
    assert probe.dtype == np.float32 and probe.shape == (256, 512, 3)
    assert np.all(np.isfinite(probe)) and probe.min() >= 0
    assert probe.max() > HALF_MAX
    # The brightest pixel is where the sun is.
    y, x = np.unravel_index(np.argmax(luminance(probe)), probe.shape[:2])
    d = latlong_directions(256)[y, x]
    assert np.degrees(np.arccos(d @ sky.sun_direction)) < 0.5


@pytest.mark.parametrize("height", [4, 16, 64, 256, 640])
@pytest.mark.parametrize("hour", [8.3, 12.0])
def test_probe_sun_energy_equals_real_solid_angle(height, hour):
    sky = PreethamSky(sun=solar_direction(hour))
    probe = render_latlong(sky, height).astype(np.float64)
    sky_only = sky.radiance(latlong_directions(height))
    omega = latlong_solid_angles(height)
    excess = ((luminance(probe) - luminance(sky_only)) * omega).sum()
    assert excess / luminance(sky.sun_radiance) == pytest.approx(SUN_SOLID_ANGLE, rel=2e-3)


def test_sun_coverage_fractions_are_bounded_on_fine_probes():
    frac = sun_coverage(solar_direction(10.0), 2048)
    assert frac.max() <= 1.0 + 1e-6 and frac.min() >= 0.0
    assert np.count_nonzero(frac) >= 4  # the disc spans several pixels at 2048 rows


def test_noon_sun_and_sky_balance_is_plausible():
    sky = PreethamSky(sun=solar_direction(12.0))
    e = horizontal_illuminance(sky, height=256)
    # Clear-sky direct-normal illuminance at ~50° altitude: 80–120 klx; diffuse fraction of the
    # global horizontal illuminance: 10–20 % measured, Preetham's sky a little brighter.
    dni = luminance(sky.sun_irradiance_normal()) * RADIANCE_UNIT
    assert 80e3 < dni < 120e3
    assert 0.10 < e["diffuse_fraction"] < 0.30
    assert 10e3 < luminance(e["sky"]) * RADIANCE_UNIT < 35e3


def test_hazier_sky_is_brighter_and_its_sun_dimmer():
    clear = PreethamSky(sun=solar_direction(12.0), turbidity=2.0)
    hazy = PreethamSky(sun=solar_direction(12.0), turbidity=6.0)
    assert luminance(hazy.sun_radiance) < luminance(clear.sun_radiance)
    assert horizontal_illuminance(hazy)["diffuse_fraction"] > horizontal_illuminance(clear)["diffuse_fraction"]


def test_low_sun_is_redder():
    low, high = PreethamSky(sun=solar_direction(7.5)), PreethamSky(sun=solar_direction(12.0))
    assert low.sun_radiance[0] / low.sun_radiance[2] > high.sun_radiance[0] / high.sun_radiance[2] > 1.0


def test_preetham_zenith_equals_zenith_luminance_and_sky_is_blue():
    sky = PreethamSky(sun=solar_direction(12.0))
    zen = sky.sky_radiance(np.array([[0.0, 1.0, 0.0]]))[0]
    assert luminance(zen) == pytest.approx(sky.zenith_luminance * 1000.0 / RADIANCE_UNIT, rel=2e-4)
    assert zen[2] > zen[0]  # blue sky


def test_circumsolar_brighter_than_ninety_degrees_away():
    sky = PreethamSky(sun=solar_direction(10.0))
    d = latlong_directions(64).reshape(-1, 3)
    gamma = np.degrees(np.arccos(np.clip(d @ sky.sun_direction, -1, 1)))
    lum = luminance(sky.sky_radiance(d[d[:, 1] > 0.5]))
    g = gamma[d[:, 1] > 0.5]
    assert np.median(lum[g < 8]) > 3 * np.median(lum[(g > 80) & (g < 100)])


def test_morning_and_afternoon_skies_mirror_east_west():
    am, pm = PreethamSky(sun=solar_direction(9.0)), PreethamSky(sun=solar_direction(15.0))
    d = latlong_directions(32)
    mirrored = d * np.array([-1.0, 1.0, 1.0])
    upper = d[..., 1] > 0
    np.testing.assert_allclose(am.sky_radiance(d[upper]), pm.sky_radiance(mirrored[upper]), rtol=1e-9)


def test_sun_position_on_the_equinox():
    noon = solar_direction(12.0, day_of_year=80, latitude_deg=36.99)
    alt = np.degrees(np.arcsin(noon[1]))
    assert alt == pytest.approx(90 - 36.99, abs=0.5)  # declination ≈ 0
    assert noon[2] > 0.5 and abs(noon[0]) < 1e-9  # due south (+Z)
    assert solar_direction(9.0)[0] > 0 and solar_direction(15.0)[0] < 0  # east in the morning
    sunrise = solar_direction(6.0, day_of_year=80, latitude_deg=36.99)
    assert abs(np.degrees(np.arcsin(sunrise[1]))) < 1.0


def test_snap_moves_at_most_half_a_pixel():
    for hour in np.linspace(7, 17, 11):
        d = solar_direction(hour)
        s = snap_to_latlong(d, 256)
        assert np.degrees(np.arccos(np.clip(d @ s, -1, 1))) <= 0.5 * np.hypot(180 / 256, 360 / 512) + 1e-9


def test_cie_overcast_distribution_and_illuminance():
    sky = CIEOvercastSky(solar_altitude_deg=50.0)
    zen = luminance(sky.sky_radiance(np.array([0.0, 1.0, 0.0])))
    hor = luminance(sky.sky_radiance(np.array([1.0, 1e-9, 0.0])))
    assert zen / hor == pytest.approx(3.0, rel=1e-6)
    e = horizontal_illuminance(sky, height=512)
    assert luminance(e["global"]) * RADIANCE_UNIT == pytest.approx(300 + 21000 * np.sin(np.radians(50)), rel=2e-3)
    assert e["diffuse_fraction"] == 1.0 and sky.sun_radiance is None
    probe = render_latlong(sky, 64)
    assert probe.max() < HALF_MAX and np.all(probe > 0)


def test_ground_is_lambertian_under_the_sky():
    sky = PreethamSky(sun=solar_direction(11.0))
    e = horizontal_illuminance(sky, height=128)["global"]
    ground = sky.radiance(np.array([0.0, -1.0, 0.0]))
    np.testing.assert_allclose(ground, np.asarray(sky.ground_albedo) * e / np.pi, rtol=1e-9)


def test_user_errors():
    with pytest.raises(InputError, match="turbidity"):
        PreethamSky(sun=solar_direction(12.0), turbidity=1.0)
    with pytest.raises(InputError, match="above the horizon"):
        PreethamSky(sun=np.array([0.0, -0.2, 1.0]))
    with pytest.raises(InputError, match="solar time"):
        solar_direction(25.0)
    with pytest.raises(InputError, match="height"):
        render_latlong(CIEOvercastSky(), 1)
    with pytest.raises(InputError, match="shape"):
        CIEOvercastSky().radiance(np.zeros((3, 2)))
