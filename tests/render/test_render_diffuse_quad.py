"""A flat diffuse quad of albedo a facing n renders a·E(n)/π before tone mapping.

E comes from the diffuse module's SH irradiance (tolerance 1e-3 relative: float32 shading) and,
independently, from brute-force integration over the probe's pixels (tolerance 1 %: the probe is
a degree-2 polynomial of direction, for which order-2 SH irradiance is exact up to quadrature).
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse.sh import sh_evaluate, sh_irradiance_coeffs, sh_project
from relightviewer.imageio import read_image, write_image
from relightviewer.lighting.probes import yaw_matrix
from relightviewer.probe.layouts import latlong_directions, latlong_solid_angles
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

ALBEDO = (0.8, 0.5, 0.2)


def _brute_force_irradiance(latlong: np.ndarray, n: np.ndarray) -> np.ndarray:
    d = latlong_directions(latlong.shape[0])
    w = latlong_solid_angles(latlong.shape[0]) * np.maximum(d @ n, 0.0)
    return np.einsum("hw,hwc->c", w, latlong.astype(np.float64))


def _facing_quad(n: np.ndarray):
    n = n / np.linalg.norm(n)
    helper = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    origin = -(u + v) * 1.0
    return quad("quad", origin, 2.0 * u, 2.0 * v, Material("m", "diffuse", albedo=ALBEDO))


def _camera_facing(n: np.ndarray) -> OrbitCamera:
    n = n / np.linalg.norm(n)
    el = np.degrees(np.arcsin(np.clip(n[1], -1, 1)))
    az = np.degrees(np.arctan2(n[0], n[2]))
    return OrbitCamera(azimuth=az, elevation=el, distance=4.0, target=(0.0, 0.0, 0.0), fov_y=30.0, max_elevation=89.9)


@pytest.mark.parametrize("normal", [(0, 0, 1), (1, 0, 0), (0, 0.999, 0.04), (-1, 0.4, -0.7), (0.3, -0.8, 0.5)])
@pytest.mark.parametrize("yaw", [0.0, 90.0, -37.0])
def test_diffuse_quad_matches_irradiance(view, smooth_probe, normal, yaw, tmp_path):
    n = np.asarray(normal, dtype=np.float64)
    n /= np.linalg.norm(n)
    view.set_scene(Scene("quad", [_facing_quad(n)]))
    view.lighting.set_probe("smooth", smooth_probe)
    cam = _camera_facing(n)
    view.render(cam, RenderSettings(env_yaw=yaw), 64, 64)
    write_image(tmp_path / "quad.exr", view.read_hdr())  # the EXR screenshot path, float32
    hdr = read_image(tmp_path / "quad.exr")
    np.testing.assert_array_equal(hdr, view.read_hdr())
    centre = hdr[24:40, 24:40].reshape(-1, 3)
    n_probe = yaw_matrix(yaw).astype(np.float64) @ n
    e_sh = sh_evaluate(sh_irradiance_coeffs(sh_project(smooth_probe)), n_probe)
    expected = np.asarray(ALBEDO) * e_sh / np.pi
    np.testing.assert_allclose(centre, np.broadcast_to(expected, centre.shape), rtol=1e-3)
    e_exact = _brute_force_irradiance(smooth_probe, n_probe)
    np.testing.assert_allclose(centre.mean(axis=0), np.asarray(ALBEDO) * e_exact / np.pi, rtol=1e-2)


def test_diffuse_quad_with_a_given_diffuse_probe(view, smooth_probe):
    """A precomputed diffuse probe (irradiance map) lights the quad the same way."""
    d = latlong_directions(64)
    coeffs = sh_irradiance_coeffs(sh_project(smooth_probe))
    irradiance_map = sh_evaluate(coeffs, d).astype(np.float32)
    n = np.array([0.0, 0.0, 1.0])
    view.set_scene(Scene("quad", [_facing_quad(n)]))
    view.lighting.set_probe("given", smooth_probe, diffuse=irradiance_map)
    view.render(_camera_facing(n), RenderSettings(), 32, 32)
    got = view.read_hdr()[16, 16]
    expected = np.asarray(ALBEDO) * sh_evaluate(coeffs, n) / np.pi
    np.testing.assert_allclose(got, expected, rtol=5e-3)


def test_smooth_probe_fixture_is_the_function(smooth_probe, smooth_fn):
    d = latlong_directions(128)
    np.testing.assert_allclose(smooth_probe, smooth_fn(d), rtol=1e-6)
