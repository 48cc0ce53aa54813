"""Background pixels equal the probe radiance in their view direction (any yaw, any layout)."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.lighting.probes import yaw_matrix
from relightviewer.probe.convert import convert_probe
from relightviewer.render import OrbitCamera, RenderSettings

pytestmark = pytest.mark.gl


@pytest.mark.parametrize("yaw", [0.0, 90.0, -123.0])
@pytest.mark.parametrize(
    "pose", [(0.0, 0.0, 60.0), (90.0, 30.0, 90.0), (-150.0, -60.0, 40.0), (45.0, 85.0, 100.0)]
)
def test_background_equals_probe_in_view_direction(view, smooth_probe, yaw, pose, smooth_fn):
    az, el, fov = pose
    view.lighting.set_probe("smooth", smooth_probe)
    cam = OrbitCamera(azimuth=az, elevation=el, distance=5.0, target=(1.0, 2.0, 3.0), fov_y=fov)
    w, h = 72, 48
    view.render(cam, RenderSettings(env_yaw=yaw, show_model=False), w, h)
    hdr = view.read_hdr()
    d = cam.pixel_directions(w, h) @ yaw_matrix(yaw).astype(np.float64).T
    expected = smooth_fn(d)
    np.testing.assert_allclose(hdr, expected, rtol=5e-3, atol=2e-3)


@pytest.mark.parametrize("layout", ["cross-h", "strip", "angular"])
def test_background_from_other_layouts(view, smooth_probe, layout, smooth_fn):
    image = convert_probe(smooth_probe, "latlong", layout, 64)
    view.lighting.set_probe("other", image, layout=layout)
    cam = OrbitCamera(azimuth=-70.0, elevation=20.0, distance=5.0, target=(0, 0, 0))
    view.render(cam, RenderSettings(show_model=False), 40, 30)
    expected = smooth_fn(cam.pixel_directions(40, 30))
    np.testing.assert_allclose(view.read_hdr(), expected, rtol=2e-2, atol=1e-2)


def test_probe_direction_convention(view):
    """Looking along −Z (the default view) shows the lat-long's centre column; +X its u = 0.75."""
    img = np.zeros((32, 64, 3), np.float32)
    img[:, 28:36] = (1.0, 0.0, 0.0)  # centre: −Z
    img[:, 44:52] = (0.0, 1.0, 0.0)  # u = 0.75: +X
    view.lighting.set_probe("marks", img)
    cam = OrbitCamera(azimuth=0.0, elevation=0.0, distance=1.0, target=(0, 0, 0), fov_y=10.0)
    view.render(cam, RenderSettings(show_model=False), 8, 8)
    assert np.argmax(view.read_hdr()[4, 4]) == 0
    cam = OrbitCamera(azimuth=-90.0, elevation=0.0, distance=1.0, target=(0, 0, 0), fov_y=10.0)  # eye on −X
    view.render(cam, RenderSettings(show_model=False), 8, 8)
    assert np.argmax(view.read_hdr()[4, 4]) == 1
    # turning the environment by −90° brings what was at −Z to +X, which the eye on −X looks at
    view.render(cam, RenderSettings(show_model=False, env_yaw=-90.0), 8, 8)
    assert np.argmax(view.read_hdr()[4, 4]) == 0


def test_hdr_at_is_the_readback(view, smooth_probe):
    view.lighting.set_probe("smooth", smooth_probe)
    cam = OrbitCamera(azimuth=12.0, elevation=7.0, distance=5.0, target=(0, 0, 0))
    view.render(cam, RenderSettings(show_model=False), 40, 24)
    hdr = view.read_hdr()
    for x, y in [(0, 0), (39, 23), (17.6, 3.2)]:
        np.testing.assert_array_equal(view.hdr_at(x, y), hdr[int(y), int(x)])
    assert view.hdr_at(-1, 3) is None and view.hdr_at(40, 0) is None


def test_hidden_background_uses_the_colour(view, smooth_probe):
    view.lighting.set_probe("smooth", smooth_probe)
    cam = OrbitCamera()
    settings = RenderSettings(show_model=False, show_background=False, background_color=(0.1, 2.0, 7e4))
    view.render(cam, settings, 8, 8)
    np.testing.assert_allclose(view.read_hdr(), np.broadcast_to([0.1, 2.0, 7e4], (8, 8, 3)), rtol=1e-6)


def test_a_sun_brighter_than_float16_survives(view):
    """A one-pixel sun of 10^6 (float16 tops out at 65504) comes back finite and above 65504."""
    img = np.full((64, 128, 3), 0.5, np.float32)
    img[20, 40] = 1.0e6
    view.lighting.set_probe("sun", img)
    u, v = (40 + 0.5) / 128, (20 + 0.5) / 64
    theta, phi = np.pi * v, 2 * np.pi * (u - 0.5)
    d = np.array([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)])
    offset = -d  # the eye sits opposite the view direction
    cam = OrbitCamera(azimuth=np.degrees(np.arctan2(offset[0], offset[2])), elevation=np.degrees(np.arcsin(offset[1])),
                      distance=1.0, target=(0, 0, 0), fov_y=8.0)
    view.render(cam, RenderSettings(show_model=False), 32, 32)
    hdr = view.read_hdr()
    assert np.isfinite(hdr).all()
    assert hdr.max() > 65504.0
    assert hdr[12:20, 12:20].max() == hdr.max()  # in the middle of the view
