"""GPU tone mapping matches the numpy reference; exposure changes are tone-map-only frames."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.render import TONEMAPS, OrbitCamera, RenderSettings
from relightviewer.render.tonemap import tonemap_levels, tonemap_reference

pytestmark = pytest.mark.gl


def _ramp() -> np.ndarray:
    """HDR values from 1e-9 to 1e9 (and 0) in every channel, shuffled across channels."""
    v = np.concatenate([[0.0], np.logspace(-9, 9, 511)]).astype(np.float32)
    rng = np.random.default_rng(0)
    img = np.stack([v, rng.permutation(v), rng.permutation(v)], axis=-1)
    return img.reshape(16, 32, 3)


@pytest.mark.parametrize("exposure", [-20.0, 0.0, 20.0])
@pytest.mark.parametrize("gamma", [0.1, 1.0, 2.2, 10.0])
@pytest.mark.parametrize("op", TONEMAPS)
def test_tonemap_matches_numpy_reference(view, exposure, gamma, op):
    hdr = _ramp()
    got = view.renderer.tonemap_image(hdr, RenderSettings(exposure=exposure, gamma=gamma, tonemap=op))
    levels = tonemap_levels(hdr, exposure, gamma, op)
    ref = tonemap_reference(hdr, exposure, gamma, op)
    diff = np.abs(got.astype(int) - ref.astype(int))
    # one code of slack where float32 GPU arithmetic and float64 land on either side of a .5
    near_half = np.abs(levels - np.floor(levels) - 0.5) < 0.05
    assert diff.max() <= 1
    assert np.all(diff[~near_half] == 0) or op == "agx"
    if op == "agx":  # the AgX polynomial in float32: allow 1 code anywhere, but rarely
        assert (diff > 0).mean() < 0.05
    # the extremes really are exercised: something saturates, something is black
    # (AgX mixes channels, so a zero channel next to bright ones is not black)
    if exposure >= 0:
        assert got.max() == 255
    if op != "agx":
        assert got.min() == 0


def test_thesis_equation_by_hand(view):
    hdr = np.array([[[0.5, 1.0, 4.0]]], np.float32)
    got = view.renderer.tonemap_image(hdr, RenderSettings(exposure=-2.0, gamma=2.0))
    expected = np.rint(np.clip(255 * (np.array([0.5, 1.0, 4.0]) * 0.25) ** 0.5, 0, 255))
    np.testing.assert_array_equal(got[0, 0], expected)


def test_frame_ldr_is_the_tone_mapped_hdr(view, smooth_probe):
    view.lighting.set_probe("smooth", smooth_probe)
    cam = OrbitCamera(azimuth=40.0, elevation=5.0, distance=3.0, target=(0, 0, 0))
    for exposure, gamma, op in [(0.0, 2.2, "gamma"), (1.5, 1.8, "aces"), (-3.0, 2.2, "reinhard")]:
        s = RenderSettings(exposure=exposure, gamma=gamma, tonemap=op, show_model=False)
        view.render(cam, s, 48, 32)
        hdr, ldr = view.read_hdr(), view.read_ldr()
        assert np.abs(ldr.astype(int) - tonemap_reference(hdr, exposure, gamma, op).astype(int)).max() <= 1


def test_exposure_change_reuses_the_hdr_frame(view, smooth_probe, monkeypatch):
    """Only the tone-mapping pass runs when exposure/gamma/tone mapper change."""
    view.lighting.set_probe("smooth", smooth_probe)
    cam = OrbitCamera(azimuth=10.0, elevation=0.0, distance=3.0, target=(0, 0, 0))
    s = RenderSettings(exposure=0.0)
    view.render(cam, s, 32, 32)
    first = view.read_ldr()
    calls = []
    programs = view.renderer.programs
    original = programs.fullscreen

    def spy(name, tonemap, extra=None):
        calls.append(name)
        return original(name, tonemap, extra)

    monkeypatch.setattr(programs, "fullscreen", spy)
    view.render(cam, s.copy(exposure=2.0, gamma=1.5), 32, 32)
    assert calls == ["tonemap.glsl"]
    brighter = view.read_ldr()
    assert brighter.astype(int).sum() > first.astype(int).sum()
    view.render(cam, s.copy(env_yaw=30.0), 32, 32)  # a real change redraws
    assert calls[1:] == ["background.glsl"]
    monkeypatch.undo()


@pytest.mark.parametrize("origin", [(0, 0), (13, 7)])
def test_render_into_a_callers_framebuffer(view, gl_ctx, smooth_probe, origin):
    """The GUI path: the frame lands in the caller's framebuffer at its viewport, unchanged."""
    view.lighting.set_probe("smooth", smooth_probe)
    cam = OrbitCamera(azimuth=33.0, elevation=12.0, distance=3.0, target=(0, 0, 0))
    s = RenderSettings(exposure=0.5, show_model=False)
    w, h = 40, 24
    target = gl_ctx.texture((64, 40), 4)
    fbo = gl_ctx.framebuffer([target])
    try:
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        out = view.render(cam, s, w, h, fbo=fbo, viewport=(*origin, w, h))
        assert out is fbo
        assert gl_ctx.viewport == (*origin, w, h)
        full = np.flipud(np.frombuffer(fbo.read(components=3), np.uint8).reshape(40, 64, 3))
        x0, y0 = origin
        region = full[40 - y0 - h: 40 - y0, x0: x0 + w]
        np.testing.assert_array_equal(region, view.read_ldr())
        outside = np.ones((40, 64), bool)
        outside[40 - y0 - h: 40 - y0, x0: x0 + w] = False
        assert full[outside].max() == 0
        # an exposure-only change reaches the caller's framebuffer too
        view.render(cam, s.copy(exposure=3.0), w, h, fbo=fbo, viewport=(*origin, w, h))
        brighter = np.flipud(np.frombuffer(fbo.read(components=3), np.uint8).reshape(40, 64, 3))
        assert brighter[40 - y0 - h: 40 - y0, x0: x0 + w].astype(int).sum() > region.astype(int).sum()
    finally:
        fbo.release()
        target.release()
