"""SH_PER_VERTEX: flat-shaded parts evaluate the SH irradiance per vertex, the same frame as per pixel.

On a flat triangle the normal is one vector and the eye is on one side of the triangle's plane,
so E(n) of the eye-facing side is one value: evaluated per vertex and interpolated it equals the
per-pixel evaluation up to float rounding (tolerance here: 1e-5 of the frame's peak).  Smooth
parts (vertex normals differ within a triangle) keep the per-pixel evaluation.

The per-pixel reference is the same scene with one vertex normal per part turned by 2e-6 rad
(above the flatness tolerance of 1e-6): the part is then drawn with the per-pixel variant, and
its irradiance changes by about 1e-6 relative, far below the tolerances.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.render.meshes import flat_shaded
from relightviewer.render.view import SceneView
from relightviewer.scene import Material, Part, Scene, default_scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl


def _not_flat(scene: Scene) -> Scene:
    """The scene with one vertex normal per part turned by 2e-6 rad (no part is flat-shaded)."""
    parts = []
    for p in scene.parts:
        normals = np.array(p.normals, dtype=np.float32, copy=True)
        normals[int(np.asarray(p.indices).reshape(-1)[0])] += np.float32([2e-6, 0.0, 0.0])
        parts.append(dataclasses.replace(p, normals=normals))
    return dataclasses.replace(scene, parts=parts)


def _frame(ctx, scene, per_vertex, cam, settings, probe=None, size=(160, 90), probe_name=None):
    view = SceneView(ctx, sh_window=None)
    try:
        view.set_scene(scene if per_vertex else _not_flat(scene))
        if probe is not None:
            view.lighting.set_probe("p", probe)
        if probe_name is not None:
            view.lighting.select(probe_name)
        view.render(cam, settings, *size)
        return view.read_hdr(), str(view.renderer.compiled_defines), view.last_lighting
    finally:
        view.release()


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
    assert all(flat_shaded(p) for p in scene.parts)
    cam = OrbitCamera()
    cam.frame(*scene.bounds(focus_only=True))
    s = RenderSettings(exposure=-1.0, sun_shadows=False)  # the shadowed case: test_sun_shadows_per_vertex_...
    per_pixel, d0, _ = _frame(gl_ctx, scene, False, cam, s)
    per_vertex, d1, _ = _frame(gl_ctx, scene, True, cam, s)
    assert "SH_PER_VERTEX" in d1 and "SH_PER_VERTEX" not in d0
    peak = float(per_pixel.max())
    assert np.abs(per_vertex - per_pixel).max() <= 1e-5 * peak


def test_back_faces_flip_the_odd_bands(gl_ctx, smooth_probe):
    """A quad seen from behind is lit by E(−n) = even − odd bands, per vertex as per pixel."""
    part = quad("q", (-1.0, -1.0, 0.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0), Material("m", "diffuse"))
    assert flat_shaded(part)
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
    assert not flat_shaded(sphere)
    cam = OrbitCamera(azimuth=30.0, elevation=20.0, distance=4.0, target=(0, 0, 0), fov_y=40.0)
    a, d, _ = _frame(gl_ctx, Scene("s", [sphere]), True, cam, RenderSettings(), smooth_probe, (64, 64))
    assert "SH_PER_VERTEX" not in d and "MATERIAL_DIFFUSE" in d


@pytest.mark.slow  # 1.0-2 s on the 2-core VM (2026-12-21)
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
        frames[pv], _, lit = _frame(gl_ctx, scene, pv, cam, RenderSettings(sun_shadows=True), None, (240, 135),
                                    probe_name=probe)
        shadowed[pv] = lit["shadows"]
    assert shadowed[True] and shadowed[False]
    a, b = frames[False], frames[True]
    rel = np.abs(a - b).max(axis=-1) / np.maximum(a.max(axis=-1), 1e-6)
    assert rel.max() <= 1e-3
