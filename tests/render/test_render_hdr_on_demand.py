"""The HDR target on demand (``render.targets.HdrOnDemand``, benchmarks/render.md 2026-12-21 20:30).

A frame that only moves the camera leaves the float32 HDR attachment unwritten (the viewer shows
the 8-bit target); whatever reads the HDR frame gets it drawn first, and gets exactly the frame a
renderer that always writes it gives: read-back, the cursor readout (one scissored pixel), an
exposure change (then tone-mapping-only again), read_ldr with other settings.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.tonemap import tonemap_reference
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

W, H = 40, 24
S = RenderSettings(occlusion=False, sun_shadows=False)
RED = Material("red", "diffuse", albedo=(0.8, 0.1, 0.1))
GREY = Material("grey", "diffuse", albedo=(0.5, 0.5, 0.5))


def _cam(azimuth: float) -> OrbitCamera:
    return OrbitCamera(azimuth=azimuth, elevation=10.0, distance=5.0, target=(0.0, 0.0, 0.0), fov_y=50.0)


def _scene() -> Scene:
    return Scene("two", [quad("wall", (-1, -1, 0), (2, 0, 0), (0, 2, 0), GREY),
                         quad("red", (-0.5, -1, 0.5), (1, 0, 0), (0, 1, 0), RED)])  # fmt: skip


@pytest.fixture
def pair(view_pair):
    """Two views of the same scene: on demand (the default) and always writing the HDR target."""

    def configure(renderer, lazy):
        renderer.hdr_on_demand.enabled = lazy
        renderer.display_background.enabled = False  # the exact background (its own tests: test_render_display_cube)

    return view_pair(_scene, configure)


def _both(pair, azimuth, settings=S):
    for v in pair:
        v.render(_cam(azimuth), settings, W, H)


def test_camera_move_skips_the_hdr_write_and_read_back_draws_it(pair):
    lazy, eager = pair
    _both(pair, 0.0)
    assert lazy.renderer.hdr_on_demand.valid  # the first frame writes it
    first = lazy.renderer.targets.read_hdr()
    _both(pair, 35.0)
    assert not lazy.renderer.hdr_on_demand.valid
    # the target itself still holds the previous frame: the write really was skipped
    np.testing.assert_array_equal(lazy.renderer.targets.read_hdr(), first)
    np.testing.assert_array_equal(lazy.read_ldr(), eager.read_ldr())
    hdr = lazy.read_hdr()
    assert lazy.renderer.hdr_on_demand.valid
    assert np.abs(hdr - first).max() > 0.01
    np.testing.assert_array_equal(hdr, eager.read_hdr())
    np.testing.assert_array_equal(lazy.read_ldr(), eager.read_ldr())


def test_any_other_change_writes_the_hdr_target(pair):
    lazy, _ = pair
    _both(pair, 0.0)
    _both(pair, 20.0)
    assert not lazy.renderer.hdr_on_demand.valid
    _both(pair, 20.0, S.copy(env_yaw=40.0))  # the lighting turned: not a camera move
    assert lazy.renderer.hdr_on_demand.valid
    np.testing.assert_array_equal(lazy.renderer.targets.read_hdr(), pair[1].read_hdr())


def test_readout_draws_one_pixel(pair):
    lazy, eager = pair
    _both(pair, 0.0)
    _both(pair, -30.0)
    ldr = lazy.read_ldr()
    for x, y in [(20.5, 12.5), (3.2, 20.9), (39.0, 0.0)]:
        np.testing.assert_array_equal(lazy.hdr_at(x, y), eager.hdr_at(x, y))
    assert not lazy.renderer.hdr_on_demand.valid  # the rest of the frame stays unwritten
    np.testing.assert_array_equal(lazy.read_ldr(), ldr)  # and the 8-bit frame unchanged
    assert lazy.hdr_at(40.0, 3.0) is None and lazy.hdr_at(float("nan"), 3.0) is None
    np.testing.assert_array_equal(lazy.read_hdr(), eager.read_hdr())


def test_exposure_change_after_a_move(pair, monkeypatch):
    lazy, eager = pair
    _both(pair, 0.0)
    _both(pair, 50.0)
    brighter = S.copy(exposure=1.5, gamma=1.8)
    _both(pair, 50.0, brighter)  # the HDR frame drawn once, tone-mapped with the new settings
    assert lazy.renderer.hdr_on_demand.valid
    np.testing.assert_array_equal(lazy.read_ldr(), eager.read_ldr())
    hdr = lazy.read_hdr()
    assert np.abs(lazy.read_ldr().astype(int) - tonemap_reference(hdr, 1.5, 1.8).astype(int)).max() <= 1
    calls = []
    programs = lazy.renderer.programs
    original = programs.fullscreen
    monkeypatch.setattr(programs, "fullscreen", lambda name, *a: calls.append(name) or original(name, *a))
    lazy.render(_cam(50.0), S.copy(exposure=-1.0), W, H)  # now tone-mapping only
    assert calls == ["tonemap.glsl"]
    eager.render(_cam(50.0), S.copy(exposure=-1.0), W, H)
    np.testing.assert_array_equal(lazy.read_ldr(), eager.read_ldr())


def test_read_ldr_with_other_settings_after_a_move(pair):
    lazy, eager = pair
    _both(pair, 0.0)
    _both(pair, 10.0)
    other = S.copy(exposure=2.0, tonemap="aces")
    np.testing.assert_array_equal(lazy.read_ldr(other), eager.read_ldr(other))
