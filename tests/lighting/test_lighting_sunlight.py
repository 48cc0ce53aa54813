"""The sun as a directional light: units, and the same total irradiance split out or left in.

Tolerances (max |E_split − E_exact(full probe)| over planes of every orientation, as a share of
the mean irradiance; E_exact is full-resolution exact summation):

* the split itself — exact irradiance of the remainder + max(0, n·s)·E_sun: 0.05 % on every
  plane whose horizon is more than two sun radii ρ from the sun (measured ≤ 0.013 %); on a plane
  that contains the sun direction (grazing), where half of the real disc is below the plane's
  horizon but a directional light is all-or-nothing, ``0.5 · ρ · E_sun / mean E`` (measured
  0.3–0.9 %: ρ/4 of the sun's irradiance, as for any finite source);
* the renderer's path — order-2 SH of the remainder + the sun: 4 % on the default scene's
  skies and the synthetic sky, 5 % on rooitou_park_1k (measured 1.3–3.0 % / 4.2 %), where order-2
  SH of the full probe is 20–34 % off.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse.exact import exact_irradiance, exact_irradiance_latlong
from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_project
from relightviewer.diffuse.sun import SunInfo, split_sun, sun_irradiance
from relightviewer.errors import InputError
from relightviewer.imageio import read_image
from relightviewer.lighting import TimeOfDay, irradiance_with_sun, sun_as_directional_light
from relightviewer.probe.layouts import latlong_directions
from relightviewer.scene import default_scene_path

SPLIT_TOLERANCE = 5e-4
SH_TOLERANCE = {"synthetic": 0.04, "sky_1200": 0.04, "sky_0800": 0.04, "rooitou_park_1k": 0.05}
NORMALS_SIZE = 16  # 32x16 lat-long grid of plane normals (every orientation), via the FFT path


def synthetic_sky() -> np.ndarray:
    """A 256-row sky gradient and ground with a 3-pixel-wide sun 10^5 times brighter than the sky."""
    d = latlong_directions(256)
    up = d[..., 1:2]
    sky = np.where(up > 0, 0.2 + 0.8 * (1 - up) ** 2, 0.15) * np.array([0.6, 0.75, 1.0])
    sun = np.array([0.5, 0.6, -0.62])
    sun /= np.linalg.norm(sun)
    disc = (d @ sun) > np.cos(np.radians(0.6))
    sky = sky.astype(np.float32)
    sky[disc] = np.array([1.0e5, 0.95e5, 0.85e5], np.float32)
    return sky


def probes(name: str, shared=None) -> np.ndarray:
    if name == "synthetic":
        return synthetic_sky()
    if name.startswith("sky_"):
        path = default_scene_path()
        if path is None:
            pytest.skip("assets/default_scene is not built")
        return read_image(path.parent / f"{name}.hdr")
    return read_image(shared / "probes" / f"{name}.hdr")


def test_directional_light_units():
    sky = synthetic_sky()
    _, sun = split_sun(sky)
    d, e = sun_as_directional_light(sun)
    assert d.dtype == np.float32 and e.dtype == np.float32 and d.shape == e.shape == (3,)
    assert float(np.linalg.norm(d)) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(e, sun.radiance * sun.solid_angle, rtol=1e-6)  # E_sun = L_sun · Ω_sun
    np.testing.assert_allclose(e, sun.irradiance, rtol=1e-6)
    assert float(e.max()) > 1.0  # the sun's irradiance outweighs a sky of radiance ~1 (π · 1 at most)
    np.testing.assert_allclose(d, sun.direction, atol=1e-6)
    d0, e0 = sun_as_directional_light(None)
    assert d0.tolist() == [0.0, 1.0, 0.0] and e0.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(InputError, match="SunInfo"):
        sun_as_directional_light((d, e))


def check_split(latlong: np.ndarray, name: str):
    rest, sun = split_sun(latlong)
    assert sun is not None, f"{name}: no sun detected"
    normals = latlong_directions(NORMALS_SIZE)
    extra = np.stack([sun.direction, np.cross(sun.direction, [0.0, 1.0, 0.0]), -sun.direction])
    extra[1] /= np.linalg.norm(extra[1])  # grazing: the plane contains the sun direction
    full = np.concatenate([exact_irradiance_latlong(latlong, NORMALS_SIZE).reshape(-1, 3),
                           exact_irradiance(latlong, extra)])
    rest_exact = np.concatenate([exact_irradiance_latlong(rest, NORMALS_SIZE).reshape(-1, 3),
                                 exact_irradiance(rest, extra)])
    n = np.concatenate([normals.reshape(-1, 3), extra])
    mean = full.mean(axis=0)
    split_err = np.abs(rest_exact + sun_irradiance(sun, n) - full) / mean  # (N, 3)
    grazing = np.abs(n @ sun.direction) <= 2 * sun.angular_radius
    assert grazing[-2] and not grazing[-1]
    assert split_err[~grazing].max() < SPLIT_TOLERANCE, f"{name}: split error {split_err[~grazing].max(axis=0)}"
    bound = 0.5 * sun.angular_radius * (sun.irradiance / mean).max()
    assert split_err[grazing].max() < bound, f"{name}: grazing split error {split_err[grazing].max()} >= {bound}"
    sh = sh_irradiance_coeffs(sh_project(rest))
    sh_err = np.abs(irradiance_with_sun(sh, sun, n) - full).max(axis=0) / mean
    assert sh_err.max() < SH_TOLERANCE[name], f"{name}: SH + sun error {sh_err}"
    unsplit = np.abs(np.maximum(irradiance_with_sun(sh_irradiance_coeffs(sh_project(latlong)), None, n), 0) - full)
    assert (unsplit.max(axis=0) / mean).max() > 2 * sh_err.max()  # why the sun is split off
    return sun


@pytest.mark.parametrize("name", ["synthetic", "sky_1200", "sky_0800"])
def test_same_irradiance_with_the_sun_split_out_or_left_in(name):
    check_split(probes(name), name)


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_same_irradiance_split_or_not_on_rooitou_park(shared_data):
    sun = check_split(probes("rooitou_park_1k", shared_data), "rooitou_park_1k")
    assert sun.power_fraction > 0.5 and sun.peak > 6e4  # a real, dominant sun near the float16 limit


def test_time_of_day_state_lights_like_the_cross_faded_probes_where_the_sun_agrees():
    """At a capture time the state (remainder SH + sun) lights like that probe's exact irradiance."""
    path = default_scene_path()
    if path is None:
        pytest.skip("assets/default_scene is not built")
    day = TimeOfDay.from_scene(path.parent)
    state = day.at(12.0)
    full = read_image(path.parent / "sky_1200.hdr")
    n = latlong_directions(8).reshape(-1, 3)
    want = exact_irradiance_latlong(full, 8).reshape(-1, 3)
    got = irradiance_with_sun(state.irradiance_sh, state.sun, n)
    assert (np.abs(got - want).max(axis=0) / want.mean(axis=0)).max() < SH_TOLERANCE["sky_1200"]


def test_irradiance_with_sun_is_the_sum_of_its_parts():
    sun = SunInfo(direction=np.array([0.0, 1.0, 0.0]), solid_angle=1e-4, radiance=np.array([1e4, 1e4, 1e4]),
                  irradiance=np.array([1.0, 1.0, 1.0]), angular_radius=0.0056, peak=1e4, pixels=1,
                  fill=np.zeros(3), power_fraction=0.5)
    white = sh_irradiance_coeffs(sh_project(np.ones((8, 16, 3), np.float32)))
    n = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.6, 0.8, 0.0]])
    got = irradiance_with_sun(white, sun, n)
    np.testing.assert_allclose(got[:, 0], np.pi + np.array([1.0, 0.0, 0.0, 0.8]), rtol=1e-6)
