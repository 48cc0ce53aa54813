"""SH_PER_VERTEX: flat-shaded parts evaluate the SH irradiance per vertex, the same frame as per pixel.

On a flat triangle the normal is one vector and the eye is on one side of the triangle's plane,
so E(n) of the eye-facing side is one value: evaluated per vertex and interpolated it equals the
per-pixel evaluation up to float rounding (tolerance here: 1e-5 of the frame's peak).  Smooth
parts (vertex normals differ within a triangle) keep the per-pixel evaluation.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.renderer import SceneRenderer, _flat_shaded
from relightviewer.scene import Material, Part, Scene, default_scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl


def _frame(ctx, scene, per_vertex, cam, settings, probe=None, size=(160, 90)):
    r = SceneRenderer(ctx, sh_window=None)
    try:
        r.sh_per_vertex = per_vertex
        r.set_scene(scene)
        if probe is not None:
            r.set_probe("p", probe)
        r.render(cam, settings, *size)
        defines = str(r.compiled_defines)
        return r.read_hdr(), defines
    finally:
        r.release()


def _sphere(n_lat=12, n_lon=24) -> Part:
    """A UV sphere with smooth (per-vertex, radial) normals: not flat."""
    th = np.linspace(0, np.pi, n_lat + 1)
    ph = np.linspace(0, 2 * np.pi, n_lon + 1)
    t, p = np.meshgrid(th, ph, indexing="ij")
    pos = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], -1).reshape(-1, 3)
    uv = np.stack([p / (2 * np.pi), 1 - t / np.pi], -1).reshape(-1, 2)
    idx = []
    for i in range(n_lat):
        for j in range(n_lon):
            a, b = i * (n_lon + 1) + j, (i + 1) * (n_lon + 1) + j
            idx += [(a, b, a + 1), (a + 1, b, b + 1)]
    return Part("sphere", pos, pos, uv, np.asarray(idx), Material("m", "diffuse", albedo=(0.7, 0.6, 0.5)))


def test_default_scene_parts_are_flat_and_the_frame_is_unchanged(gl_ctx):
    scene = default_scene()
    assert all(_flat_shaded(p) for p in scene.parts)
    cam = OrbitCamera()
    cam.frame(*scene.bounds(focus_only=True))
    s = RenderSettings(exposure=-1.0)
    per_pixel, d0 = _frame(gl_ctx, scene, False, cam, s)
    per_vertex, d1 = _frame(gl_ctx, scene, True, cam, s)
    assert "SH_PER_VERTEX" in d1 and "SH_PER_VERTEX" not in d0
    peak = float(per_pixel.max())
    assert np.abs(per_vertex - per_pixel).max() <= 1e-5 * peak


def test_back_faces_flip_the_odd_bands(gl_ctx, smooth_probe):
    """A quad seen from behind is lit by E(−n) = even − odd bands, per vertex as per pixel."""
    part = quad("q", (-1.0, -1.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0), Material("m", "diffuse"))
    assert _flat_shaded(part)
    front = OrbitCamera(azimuth=0.0, elevation=10.0, distance=4.0, target=(0, 0, 0), fov_y=40.0)
    back = OrbitCamera(azimuth=180.0, elevation=10.0, distance=4.0, target=(0, 0, 0), fov_y=40.0)
    s = RenderSettings(show_background=False, background_color=(0.0, 0.0, 0.0), env_yaw=25.0)
    frames = {}
    for name, cam in (("front", front), ("back", back)):
        for pv in (False, True):
            frames[name, pv] = _frame(gl_ctx, Scene("q", [part]), pv, cam, s, smooth_probe, (48, 48))[0]
        np.testing.assert_allclose(frames[name, True], frames[name, False], rtol=1e-5, atol=1e-7)
    c = slice(20, 28)
    # the probe is brighter towards +z: the two sides really differ (the flip is exercised)
    assert abs(frames["front", True][c, c].mean() - frames["back", True][c, c].mean()) > 0.05


def test_smooth_parts_keep_per_pixel_sh(gl_ctx, smooth_probe):
    sphere = _sphere()
    assert not _flat_shaded(sphere)
    cam = OrbitCamera(azimuth=30.0, elevation=20.0, distance=4.0, target=(0, 0, 0), fov_y=40.0)
    a, d = _frame(gl_ctx, Scene("s", [sphere]), True, cam, RenderSettings(), smooth_probe, (64, 64))
    b, _ = _frame(gl_ctx, Scene("s", [sphere]), False, cam, RenderSettings(), smooth_probe, (64, 64))
    assert "SH_PER_VERTEX" not in d
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("probe", ["early morning"])
def test_sun_shadows_per_vertex_match_per_pixel(gl_ctx, probe):
    """With sun shadows the flat variant also interpolates the shadow-map coordinates (affine
    in the position for a fixed normal): per pixel within 1e-3 relative — the only change is
    rounding, which moves the PCF weights of shadow-edge texels a little."""
    scene = default_scene()
    cam = OrbitCamera()
    cam.frame(*scene.bounds(focus_only=True))
    frames, shadowed = {}, {}
    for pv in (False, True):
        r = SceneRenderer(gl_ctx)
        try:
            r.sh_per_vertex = pv
            r.set_scene(scene)
            r.use_probe(probe)
            r.render(cam, RenderSettings(sun_shadows=True), 240, 135)
            frames[pv] = r.read_hdr()
            shadowed[pv] = r.last_lighting["shadows"]
        finally:
            r.release()
    assert shadowed[True] and shadowed[False]
    a, b = frames[False], frames[True]
    rel = np.abs(a - b).max(axis=-1) / np.maximum(a.max(axis=-1), 1e-6)
    assert rel.max() <= 1e-3
