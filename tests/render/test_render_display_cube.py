"""Camera-only frames' background from the tone-mapped display cube (``render.background.DisplayBackground``).

* the cube's texels are the exact background's tone-mapped values (numpy twin, one code), in
  the GL face layout;
* a camera-only frame's background is the exact one within ``BOUND`` codes on a smooth probe
  (the model's pixels identical), also blended, blurred and with opacity;
* the cube is rebuilt when exposure, the probe or a background setting changes, and not for a
  camera move or the environment's rotation;
* frames whose HDR target is written are unchanged bit for bit; read-back and the same frame
  asked again (the camera stopped) give the exact frame; the sun disc on screen and the
  false-colour view keep the exact pass.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.probe.layouts import latlong_directions
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.tonemap import tonemap_reference
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

W, H = 64, 40
S = RenderSettings(occlusion=False, sun_shadows=False, exposure=-0.5)
#: codes a camera-only frame's background may differ from the exact one on the smooth probe
#: (tone mapping and bilinear filtering do not commute between texel centres)
BOUND = 1
GREY = Material("grey", "diffuse", albedo=(0.5, 0.5, 0.5))


def _cam(azimuth: float, elevation: float = 10.0) -> OrbitCamera:
    return OrbitCamera(azimuth=azimuth, elevation=elevation, distance=5.0, target=(0.0, 0.0, 0.0), fov_y=60.0)


def _scene() -> Scene:
    return Scene("wall", [quad("wall", (-1, -1, 0), (2, 0, 0), (0, 2, 0), GREY)])


@pytest.fixture
def pair(view_pair):
    """The same scene twice: with the display cube (the default) and always the exact background."""

    def configure(renderer, display):
        renderer.display_background.enabled = display

    return view_pair(_scene, configure)


def _move(pair, azimuth, settings=S, elevation=10.0):
    """A frame at ``azimuth`` after one elsewhere (so that it is a camera-only frame)."""
    for v in pair:
        v.render(_cam(azimuth + 7.0, elevation), settings, W, H)
        v.render(_cam(azimuth, elevation), settings, W, H)


def _ldr(view) -> np.ndarray:
    return view.renderer.targets.read_ldr(alpha=True).astype(int)  # the target as shown, no redraw


def test_cube_texels_are_the_tone_mapped_environment(pair):
    lazy, _ = pair
    _move(pair, 30.0)
    cache = lazy.renderer.display_background
    assert lazy.renderer.hdr_on_demand.approximate and cache.builds == 1
    env = np.asarray(lazy.lighting.resolve().environment.cube, np.float32)
    n = env.shape[1]
    assert cache.cube.size == (n, n)
    for face in range(6):
        got = np.frombuffer(cache.cube.read(face), np.uint8).reshape(n, n, 4).astype(int)
        ref = tonemap_reference(env[face], S.exposure, S.gamma).astype(int)
        assert np.abs(got[..., :3] - ref).max() <= 1, face
        assert (got[..., 3] == 255).all()


@pytest.mark.parametrize("settings", [S, S.copy(gamma=1.0, tonemap="aces", exposure=0.7),
                                      S.copy(background_strength=0.6, background_opacity=0.5)])  # fmt: skip
def test_camera_only_frame_within_the_bound_of_the_exact_one(pair, settings):
    lazy, eager = pair
    for azimuth in (0.0, 75.0, 200.0):
        _move(pair, azimuth, settings)
        assert lazy.renderer.hdr_on_demand.approximate and not eager.renderer.hdr_on_demand.approximate
        got, want = _ldr(lazy), _ldr(eager)
        assert np.abs(got - want).max() <= BOUND, azimuth
        np.testing.assert_array_equal(got[..., 3], want[..., 3])  # the opacity exactly


def test_the_model_pixels_are_unchanged(pair):
    lazy, eager = pair
    _move(pair, 20.0, elevation=0.0)
    got, want = _ldr(lazy), _ldr(eager)
    differs = (got != want).any(-1)
    assert differs.any()
    # every pixel that differs is one where the exact frame shows the background alone
    eager.render(_cam(20.0, 0.0), S.copy(show_model=False), W, H)
    background = (eager.renderer.targets.read_ldr(alpha=True).astype(int) == want).all(-1)
    assert (~background).sum() > 100  # the wall covers part of the frame
    assert not (differs & ~background).any()


def test_blend_and_blur_within_the_bound(pair, gl_ctx, smooth_fn):
    d = latlong_directions(64)
    other = (0.4 * smooth_fn(d[..., [2, 1, 0]]) + 0.3).astype(np.float32)
    for v in pair:
        v.lighting.set_probe("other", other, select=False)
        v.lighting.set_blend("smooth", "other", 0.35)
    cache = pair[0].renderer.display_background
    for settings in (S, S.copy(background_blur=0.4)):
        _move(pair, 110.0, settings)
        assert pair[0].renderer.hdr_on_demand.approximate
        assert np.abs(_ldr(pair[0]) - _ldr(pair[1])).max() <= BOUND
    builds = cache.builds
    for v in pair:
        v.lighting.set_blend("smooth", "other", 0.8)
    _move(pair, 110.0)
    assert cache.builds == builds + 1
    assert np.abs(_ldr(pair[0]) - _ldr(pair[1])).max() <= BOUND


def test_rebuilt_only_when_what_it_shows_changes(pair, smooth_fn):
    lazy, _ = pair
    cache = lazy.renderer.display_background
    _move(pair, 0.0)
    assert cache.builds == 1
    _move(pair, 90.0)
    _move(pair, 90.0, S.copy(env_yaw=30.0))  # probe space: the rotation is the lookup's
    _move(pair, 90.0, S.copy(sun_shadows=True, shading="thesis"))  # nor what lights the model
    assert cache.builds == 1
    for i, change in enumerate([S.copy(exposure=0.5), S.copy(exposure=0.5, gamma=1.6),
                                S.copy(exposure=0.5, gamma=1.6, background_strength=0.5)]):  # fmt: skip
        _move(pair, 90.0, change)
        assert cache.builds == 2 + i
        assert np.abs(_ldr(lazy) - _ldr(pair[1])).max() <= BOUND
    before = cache.cube.read(0)
    for v in pair:
        v.lighting.set_probe("smooth", (0.25 * smooth_fn(latlong_directions(128))).astype(np.float32))
    _move(pair, 90.0, S.copy(exposure=0.5, gamma=1.6, background_strength=0.5))
    assert cache.builds == 5 and cache.cube.read(0) != before
    assert np.abs(_ldr(lazy) - _ldr(pair[1])).max() <= BOUND


def test_hdr_frames_unchanged_bit_for_bit(pair):
    lazy, eager = pair
    for v in pair:
        v.render(_cam(15.0), S, W, H)  # a first frame writes the HDR target: the exact pass
    assert not lazy.renderer.hdr_on_demand.approximate
    np.testing.assert_array_equal(_ldr(lazy), _ldr(eager))
    np.testing.assert_array_equal(lazy.renderer.targets.read_hdr(), eager.renderer.targets.read_hdr())
    _move(pair, 50.0)
    assert lazy.renderer.hdr_on_demand.approximate
    for x, y in [(3.5, 2.5), (40.0, 30.0)]:  # the readout: exact pixels
        np.testing.assert_array_equal(lazy.hdr_at(x, y), eager.hdr_at(x, y))
    np.testing.assert_array_equal(lazy.read_hdr(), eager.read_hdr())
    np.testing.assert_array_equal(_ldr(lazy), _ldr(eager))  # drawing the HDR frame redrew the 8-bit one exactly
    lazy.render(_cam(50.0), S.copy(exposure=1.0), W, H)  # then an exposure change: the tone-map pass
    eager.render(_cam(50.0), S.copy(exposure=1.0), W, H)
    np.testing.assert_array_equal(_ldr(lazy), _ldr(eager))


def test_read_back_and_a_repeated_frame_are_exact(pair):
    lazy, eager = pair
    _move(pair, 140.0)
    approximate = _ldr(lazy)
    assert lazy.renderer.hdr_on_demand.approximate
    assert (approximate != _ldr(eager)).any()  # the smooth probe does move a few pixels by a code
    np.testing.assert_array_equal(lazy.read_ldr(), eager.read_ldr())
    assert not lazy.renderer.hdr_on_demand.approximate and lazy.renderer.hdr_on_demand.valid
    _move(pair, 160.0)
    assert lazy.renderer.hdr_on_demand.approximate
    lazy.render(_cam(160.0), S, W, H)  # the camera stopped: the exact frame, HDR written
    assert lazy.renderer.hdr_on_demand.valid and not lazy.renderer.hdr_on_demand.approximate
    np.testing.assert_array_equal(_ldr(lazy), _ldr(eager))
    draws = lazy.renderer.display_background.builds, lazy.renderer.hdr_on_demand.valid
    lazy.render(_cam(160.0), S, W, H)  # and again: nothing drawn
    assert (lazy.renderer.display_background.builds, lazy.renderer.hdr_on_demand.valid) == draws


def test_sun_disc_on_screen_and_false_colour_keep_the_exact_pass(view, smooth_fn):
    d = latlong_directions(128)
    sun_dir = np.array([0.0, 0.2, -1.0]) / np.linalg.norm([0.0, 0.2, -1.0])
    sky = 0.5 * smooth_fn(d)
    sky[(d @ sun_dir) >= np.cos(np.radians(2.0))] += (4000.0, 3600.0, 3000.0)
    view.lighting.set_probe("sunny", sky.astype(np.float32))
    settings = RenderSettings(show_model=False, exposure=-2.0)
    facing = OrbitCamera(azimuth=0.0, elevation=-11.3, distance=5.0, target=(0, 0, 0), fov_y=40.0)
    away = OrbitCamera(azimuth=180.0, elevation=-30.0, distance=5.0, target=(0, 0, 0), fov_y=40.0)
    demand = view.renderer.hdr_on_demand
    view.render(away, settings, 48, 24)
    view.render(facing, settings, 48, 24)  # the disc on screen: the exact pass
    assert demand.missing() is not None and not demand.approximate
    assert view.renderer.targets.read_ldr().max() == 255
    view.render(away, settings, 48, 24)  # the disc behind the camera: the display cube
    assert demand.approximate
    view.render(facing, settings.copy(tonemap="ev"), 48, 24)
    view.render(away, settings.copy(tonemap="ev"), 48, 24)
    assert demand.missing() is not None and not demand.approximate


def test_camera_only_frames_draw_without_the_float_output(pair):
    lazy, eager = pair
    _move(pair, 65.0)
    variants = lazy.renderer.compiled_defines
    assert any(name == "model.glsl" and ("LDR_ONLY", None) in defines for name, defines in variants)
    assert ("background.glsl", (("DISPLAY_CUBE", None), ("LDR_ONLY", None))) in variants
    assert not any(("DISPLAY_CUBE", None) in defines for _, defines in eager.renderer.compiled_defines)
    np.testing.assert_array_equal(lazy.read_hdr(), eager.read_hdr())  # drawn with both outputs when read
