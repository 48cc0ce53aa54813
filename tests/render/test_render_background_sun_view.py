"""The background's sun disc is drawn only where it can be on screen (``sun_disc_in_view``).

* numpy: for random cameras, aspects, fields of view and suns, the test says "not in view"
  only where no view direction of the frame (a 65 × 65 grid over it, its edges and corners
  included) lies within the disc's radius — and it does say so for most suns;
* GL: a sun swept across the top and side edges of the frame gives frames identical to those
  drawn with the disc test forced on, with the disc visible in some and skipped in others.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.probe.layouts import latlong_directions
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render import background as bg
from relightviewer.render.background import sun_disc_in_view

SUN_DIR = np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)  # 45° up, towards +Z
SUN_RADIUS = np.radians(2.0)


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_not_in_view_only_where_no_pixel_sees_the_disc():
    rng = np.random.default_rng(12)
    p = np.linspace(-1.0, 1.0, 65)
    px, py = (a.ravel() for a in np.meshgrid(p, p))
    skipped = 0
    for _ in range(400):
        cam = OrbitCamera(azimuth=rng.uniform(-180, 180), elevation=rng.uniform(-80, 80), distance=5.0,
                          target=(0, 0, 0), fov_y=rng.uniform(15, 100))
        aspect = rng.uniform(0.4, 2.5)
        radius = np.radians(rng.uniform(0.25, 6.0))
        right, up, forward = cam.basis()
        t = np.tan(np.radians(cam.fov_y) / 2)
        # half the suns near the view (within 1.5 fields of view of its axis), half anywhere
        sun = _unit(rng.normal(size=3)) if rng.random() < 0.5 else _unit(forward + rng.normal(size=3) * 1.5 * t)
        dirs = _unit(forward + px[:, None] * (t * aspect) * right + py[:, None] * t * up)
        seen = bool((dirs @ sun >= np.cos(radius)).any())
        got = sun_disc_in_view(sun, (right, up, forward), t, aspect, radius)
        if seen:
            assert got, (cam, aspect, radius, sun)
        skipped += not got
    assert skipped > 150  # the test is not vacuous: most suns are off screen and skipped


def _sunny_probe(smooth_fn) -> np.ndarray:
    d = latlong_directions(128)
    sky = 0.5 * smooth_fn(d)
    sky[(d @ SUN_DIR) >= np.cos(SUN_RADIUS)] += (4000.0, 3600.0, 3000.0)
    return sky.astype(np.float32)


@pytest.mark.gl
def test_frames_equal_with_the_disc_forced_on(view, smooth_fn, monkeypatch):
    view.lighting.set_probe("sunny", _sunny_probe(smooth_fn))
    settings = RenderSettings(show_model=False)
    w, h = 48, 24  # aspect 2: the sun crosses a side edge at ~36° and the top edge at ~20°
    cams = [OrbitCamera(azimuth=180.0, elevation=-45.0 + d, distance=5.0, target=(0, 0, 0), fov_y=40.0)
            for d in (0.0, 21.0, 21.8, 22.3, 40.0)]
    cams += [OrbitCamera(azimuth=180.0 + a, elevation=-45.0, distance=5.0, target=(0, 0, 0), fov_y=40.0)
             for a in (37.0, 38.5, 41.0, 120.0)]
    calls, decided = [], []
    real = bg.sun_disc_in_view

    def spy(*args):
        calls.append(real(*args))
        return calls[-1]

    for cam in cams:  # a camera move draws the HDR target on demand: read_hdr may draw again
        monkeypatch.setattr(bg, "sun_disc_in_view", spy)
        view.render(cam, settings, w, h)
        frame = view.read_hdr()
        monkeypatch.setattr(bg, "sun_disc_in_view", lambda *args: True)
        view.renderer.invalidate()  # the same frame, redrawn
        view.render(cam, settings, w, h)
        forced = view.read_hdr()
        np.testing.assert_array_equal(frame, forced)
        decided.append((calls[-1], float(forced.max()) > 1000.0))  # (drawn, disc visible)
    assert all(drawn for drawn, visible in decided if visible)
    assert sum(visible for _, visible in decided) >= 4           # the disc on screen, also cut by an edge
    assert sum(not drawn for drawn, _ in decided) >= 3           # and skipped when it is not
