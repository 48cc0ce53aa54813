"""Frame-time measures of the renderer that must not change the frame (benchmarks/render.md, 2026-12-21).

* each part's front faces are drawn before its back faces (``render.faces.FaceOrder`` reorders
  the index buffer when the eye moves to another side of a triangle): the same triangles, front
  faces first; a surface seen from behind is still drawn, two-sided, and a near back face
  still hides a farther front face; a part over ``MAX_TRIANGLES`` keeps its order;
* on software GL the HDR target is RGB32F: the frame is the same as with the RGBA32F target,
  and the background's alpha survives a tone-mapping-only change in the 8-bit target.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.render import OrbitCamera, RenderSettings, faces
from relightviewer.render.targets import FrameTargets
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

GREY = Material("grey", "diffuse", albedo=(0.5, 0.5, 0.5))
RED = Material("red", "diffuse", albedo=(0.8, 0.1, 0.1))
BLACK = RenderSettings(show_background=False, occlusion=False, sun_shadows=False)
W = H = 24
CENTRE = (slice(9, 15), slice(9, 15))


def _cam(azimuth: float) -> OrbitCamera:
    return OrbitCamera(azimuth=azimuth, elevation=0.0, distance=6.0, target=(0.0, 0.0, 0.0), fov_y=40.0)


def test_back_faces_are_drawn_after_the_front_faces(view, smooth_probe):
    view.lighting.set_probe("smooth", smooth_probe)
    # a square facing +Z seen from -Z: only its back face is on screen, and it is drawn
    view.set_scene(Scene("back", [quad("wall", (-1, -1, 0), (2, 0, 0), (0, 2, 0), GREY)]))
    view.render(_cam(180.0), BLACK, W, H)
    assert view.read_hdr()[CENTRE].min() > 0.05
    # a red square facing away from the eye (back face, z = 1) in front of a grey one facing
    # it (front face, z = -1): the near back face wins although the front face is drawn first
    near_back = quad("near", (1, -1, 1), (-2, 0, 0), (0, 2, 0), RED)
    far_front = quad("far", (-1, -1, -1), (2, 0, 0), (0, 2, 0), GREY)
    view.set_scene(Scene("two", [far_front, near_back]))
    view.render(_cam(0.0), BLACK, W, H)
    c = view.read_hdr()[CENTRE].reshape(-1, 3)
    assert (c[:, 0] > 4 * c[:, 1]).all()  # red, not grey


def _box() -> Scene:
    """A closed 2 m cube (outward counter-clockwise faces) as one part."""
    sides = [quad(f"s{i}", o, u, v, GREY) for i, (o, u, v) in enumerate([
        ((-1, -1, 1), (2, 0, 0), (0, 2, 0)), ((1, -1, -1), (-2, 0, 0), (0, 2, 0)),
        ((1, -1, 1), (0, 0, -2), (0, 2, 0)), ((-1, -1, -1), (0, 0, 2), (0, 2, 0)),
        ((-1, 1, 1), (2, 0, 0), (0, 0, -2)), ((-1, -1, -1), (2, 0, 0), (0, 0, 2))])]
    pos = np.concatenate([s.positions for s in sides])
    idx = np.concatenate([s.indices + 4 * i for i, s in enumerate(sides)])
    part = sides[0].__class__("box", pos, np.concatenate([s.normals for s in sides]),
                              np.concatenate([s.uvs for s in sides]), idx, GREY)
    return Scene("box", [part])


def test_index_buffer_holds_the_same_triangles_front_faces_first(view, smooth_probe, monkeypatch):
    view.lighting.set_probe("smooth", smooth_probe)
    view.set_scene(_box())
    gp = view.renderer._parts[0]
    before = np.frombuffer(gp.ibo.read(), np.uint32).reshape(-1, 3)
    pos = np.asarray(gp.part.positions, np.float64)
    for azimuth, elevation in ((0.0, 0.0), (135.0, 30.0), (-60.0, -45.0)):
        cam = OrbitCamera(azimuth=azimuth, elevation=elevation, distance=6.0, target=(0, 0, 0), fov_y=40.0)
        view.render(cam, BLACK, W, H)
        tri = np.frombuffer(gp.ibo.read(), np.uint32).reshape(-1, 3)
        assert sorted(map(tuple, tri)) == sorted(map(tuple, before))
        n = np.cross(pos[tri[:, 1]] - pos[tri[:, 0]], pos[tri[:, 2]] - pos[tri[:, 0]])
        front = np.einsum("ij,ij->i", n, cam.eye() - pos[tri[:, 0]]) > 0
        k = int(front.sum())
        assert 2 <= k <= 6 and front[:k].all() and not front[k:].any()  # 1-3 sides seen, first
    monkeypatch.setattr(faces, "MAX_TRIANGLES", 4)  # a part over the limit keeps its order
    view.set_scene(_box())
    gp = view.renderer._parts[0]
    view.render(_cam(0.0), BLACK, W, H)
    np.testing.assert_array_equal(np.frombuffer(gp.ibo.read(), np.uint32).reshape(-1, 3), before)


def test_rgb32f_target_gives_the_rgba32f_frame(view, smooth_probe):
    r = view.renderer
    if not r.software_gl:
        pytest.skip("RGB32F is the software-GL target")
    assert r.targets.hdr_alpha is False
    view.lighting.set_probe("smooth", smooth_probe)
    view.set_scene(Scene("wall", [quad("wall", (-1, -1, 0), (2, 0, 0), (0, 2, 0), GREY)]))
    s = RenderSettings(background_opacity=0.5, occlusion=False, sun_shadows=False)
    frames = []
    for hdr_alpha in (False, True):
        r.targets.release()
        r.targets = FrameTargets(r.ctx, hdr_alpha=hdr_alpha)
        view.render(_cam(20.0), s, W, H)
        assert r.hdr_texture.components == (4 if hdr_alpha else 3)
        hdr, ldr = view.read_hdr(), view.read_ldr()
        view.render(_cam(20.0), s.copy(exposure=1.0), W, H)  # tone-mapping pass only
        frames.append((hdr, ldr, view.read_ldr(), view.read_hdr(max_size=8)))
    for a, b in zip(*frames, strict=True):
        np.testing.assert_array_equal(a, b)
    ldr_after = frames[0][2]
    assert set(np.unique(ldr_after[..., 3])) == {128, 255}  # the background's alpha kept
