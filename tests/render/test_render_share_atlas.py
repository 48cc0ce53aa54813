"""The share atlas (render.share_atlas): packing, re-meshed triangles' parents, the atlas's
contents against the per-vertex interpolation, and a frame against the per-vertex path."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.lighting.occlusion import compute_occlusion, subdivide
from relightviewer.render import OrbitCamera, RenderSettings, share_atlas
from relightviewer.render.share_atlas import PAD, ShareAtlas, parent_triangles, plan_atlas, shelf_pack
from relightviewer.scene import Material, Part, Scene
from relightviewer.scene.procedural import quad

GREY = Material("grey", "diffuse", albedo=(0.5, 0.5, 0.5))


def _overlaps(rects: np.ndarray) -> int:
    """Pairs of (x0, y0, x1, y1) rectangles that share area."""
    r = np.asarray(rects)
    a, b = r[:, None], r[None]
    hit = (a[..., 0] < b[..., 2]) & (b[..., 0] < a[..., 2]) & (a[..., 1] < b[..., 3]) & (b[..., 1] < a[..., 3])
    return int(np.triu(hit, 1).sum())


def test_shelf_packing_has_no_overlaps_and_keeps_every_rectangle_inside():
    rng = np.random.default_rng(2)
    sizes = rng.integers(1, 40, size=(300, 2))
    origins, height = shelf_pack(sizes, 160)
    rects = np.concatenate([origins, origins + sizes], axis=1)
    assert _overlaps(rects) == 0
    assert rects[:, :2].min() >= 0 and rects[:, 2].max() <= 160 and rects[:, 3].max() <= height
    assert height < 2.0 * (sizes.prod(axis=1).sum() / 160)  # shelves, not one rectangle a row
    with pytest.raises(ValueError, match="does not fit"):
        shelf_pack([[200, 3]], 160)


def _part() -> Part:
    """A wall, a floor and a sliver (4 m by 2 cm) in one part: three planes, a thin triangle."""
    parts = [quad("a", (0, 0, 0), (4, 0, 0), (0, 3, 0), GREY), quad("b", (0, 0, 0), (0, 0, 3), (4, 0, 0), GREY),
             quad("c", (0, 3, 0), (4, 0, 0), (0, 0.02, 0.01), GREY)]  # fmt: skip
    pos = np.concatenate([p.positions for p in parts])
    idx = np.concatenate([p.indices + 4 * i for i, p in enumerate(parts)])
    return Part("mix", pos, np.concatenate([p.normals for p in parts]), np.concatenate([p.uvs for p in parts]),
                idx, GREY)  # fmt: skip


def test_every_triangle_has_its_own_rectangle_with_its_padding():
    part = _part()
    plan = plan_atlas(part.positions, part.indices, 0.05)
    w, h = plan.size
    assert _overlaps(plan.rects) == 0
    assert plan.rects[:, :2].min() >= 0 and plan.rects[:, 2].max() <= w and plan.rects[:, 3].max() <= h
    lo, hi = plan.rects[:, None, :2], plan.rects[:, None, 2:]
    assert np.all(plan.corner_xy >= lo + PAD - 1e-9) and np.all(plan.corner_xy <= hi - PAD + 1e-9)
    # the world -> texel map sends each corner to its place; uvs are texels over (W, 2H)
    tri = np.asarray(part.indices, np.int64)
    xy = plan.texel_xy(part.positions[tri].reshape(-1, 3), np.repeat(np.arange(len(tri)), 3)).reshape(-1, 3, 2)
    np.testing.assert_allclose(xy, plan.corner_xy, atol=1e-9)
    np.testing.assert_allclose(plan.corner_uv, plan.corner_xy / [w, 2 * h], atol=1e-6)
    # the 5 m diagonal is 100 texels long; the 2.2 cm sliver is stretched across to 3 texels
    extent = plan.corner_xy.max(axis=1) - plan.corner_xy.min(axis=1)
    assert extent.max() == pytest.approx(100.0, abs=1e-6) and extent.min(axis=1).min() >= 3.0 - 1e-9


def test_each_remeshed_triangle_finds_the_original_it_lies_in():
    wall = quad("wall", (-3, 0, 0), (6, 0, 0), (0, 3, 0), GREY)
    eave = quad("eave", (-3, 3, 0), (6, 0, 0), (0, 0, 1.5), GREY)  # over the wall, facing down
    ground = quad("ground", (-6, 0, 6), (12, 0, 0), (0, 0, -12), GREY)
    parts = [wall, eave, ground]
    occ = compute_occlusion(parts, samples=32, max_edge=1.0, min_edge=0.25)
    for part in parts:
        t = occ.parts[part.name]
        parent = parent_triangles(part.positions, part.indices, t.positions, t.indices)
        assert len(t.indices) > len(part.indices) and np.all(parent >= 0)
        corners = np.asarray(t.positions, np.float64)[np.asarray(t.indices, np.int64)]  # (F, 3, 3)
        a, b, c = (np.asarray(part.positions, np.float64)[np.asarray(part.indices)[parent][:, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        for k in range(3):  # every corner, not only the centroid, lies in the parent (coplanar, inside)
            p = corners[:, k]
            assert np.abs(np.einsum("ij,ij->i", p - a, n)).max() < 1e-5 * np.linalg.norm(n, axis=1).min()
            for u, v in ((b, c), (c, a), (a, b)):
                assert np.einsum("ij,ij->i", np.cross(u - p, v - p), n).min() > -1e-6
    # a triangle in no original (here: moved off the plane) has none
    moved = np.asarray(occ.parts["wall"].positions) + [0.0, 0.0, 0.5]
    assert np.all(parent_triangles(wall.positions, wall.indices, moved, occ.parts["wall"].indices) == -1)


def test_a_part_gets_an_atlas_where_its_remesh_is_dense(monkeypatch):
    wall = quad("wall", (0, 0, 0), (4, 0, 0), (0, 3, 0), GREY)  # 12 m2, 2 triangles
    pos, nrm, uv, idx = subdivide(wall.positions, wall.normals, wall.uvs, wall.indices, 0.3)
    fine, extra = _Transfer(pos, idx), len(idx) - 2

    def texel(density):  # the texel at which the re-mesh has this many extra triangles per edge square
        return np.sqrt(density * 12.0 / extra) / share_atlas.TEXELS_PER_EDGE

    dense, sparse = texel(2.0 * share_atlas.MIN_DENSITY), texel(0.5 * share_atlas.MIN_DENSITY)
    assert share_atlas.atlas_wanted(wall, fine, True, dense)
    assert not share_atlas.atlas_wanted(wall, fine, True, sparse)  # the fetch would cost what it saves
    assert not share_atlas.atlas_wanted(wall, fine, False, dense)  # not flat-shaded
    assert not share_atlas.atlas_wanted(wall, _Transfer(wall.positions, wall.indices), True, dense)  # not finer
    monkeypatch.setattr(share_atlas, "ATLAS_ENABLED", False)
    assert not share_atlas.atlas_wanted(wall, fine, True, dense)


class _Transfer:
    def __init__(self, positions, indices):
        self.positions, self.indices = positions, indices


def _bilinear(img: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """GL_LINEAR of ``img`` (rows = y) at texel coordinates ``xy`` (centres at +0.5)."""
    x, y = xy[:, 0] - 0.5, xy[:, 1] - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    at = lambda i, j: img[np.clip(j, 0, img.shape[0] - 1), np.clip(i, 0, img.shape[1] - 1)]  # noqa: E731
    return (at(x0, y0) * (1 - fx) * (1 - fy) + at(x0 + 1, y0) * fx * (1 - fy)
            + at(x0, y0 + 1) * (1 - fx) * fy + at(x0 + 1, y0 + 1) * fx * fy)  # fmt: skip


@pytest.mark.gl
def test_sampled_atlas_shares_are_the_interpolated_vertex_shares(gl_ctx):
    part = _part()
    pos, nrm, uv, idx = subdivide(part.positions, part.normals, part.uvs, part.indices, 0.4)
    texel = 0.05
    atlas = ShareAtlas(gl_ctx, part, _Transfer(pos, idx), texel)
    try:
        rng = np.random.default_rng(7)
        tri = np.asarray(idx, np.int64)
        f = rng.integers(0, len(tri), 4000)
        w = rng.dirichlet((1.0, 1.0, 1.0), len(f))
        w[:1000] = rng.dirichlet((1.0, 1.0, 0.05), 1000)  # many points near an edge: the padding is read
        p = np.einsum("nk,nkj->nj", w, np.asarray(pos, np.float64)[tri[f]])
        parent = parent_triangles(part.positions, part.indices, pos, idx)[f]
        xy = atlas.plan.texel_xy(p, parent)
        height = atlas.plan.size[1]
        x = np.asarray(pos, np.float64)
        fields = {  # front: linear in the position (the bilinear read is exact but for 8 bits); back: curved
            0: lambda q: 0.15 + 0.12 * q[:, [0]] + 0.1 * q[:, [1]] * np.array([[1.0, 0.5, 0.2]]) + 0.05 * q[:, [2]],
            1: lambda q: 0.5 + 0.4 * np.sin(1.5 * q[:, [0]] + q[:, [2]]) * np.array([[1.0, 0.8, 0.6]]),
        }
        shares = np.stack([fields[0](x), fields[1](x)], axis=1).astype(np.float32)  # (V, 2, 3)
        atlas.update(shares)
        img = np.frombuffer(atlas.texture.read(), np.uint8).reshape(2 * height, atlas.plan.size[0], 4)[..., :3] / 255.0
        # |grad| per metre: <= 0.17 on the front, <= 0.64 on the back; 8 bits round to 0.5 / 255
        for side, most, tol in ((0, 0.6 / 255, 0.6 / 255 + 0.17 * texel), (1, 0.6 / 255 + 0.64 * texel / 4,
                                                                          0.6 / 255 + 0.64 * texel)):  # fmt: skip
            want = np.einsum("nk,nkc->nc", w, shares[tri[f], side])
            got = _bilinear(img, xy + [0.0, side * height])
            err = np.abs(got - want).max(axis=1)
            # linear on the front: exact but for the 8 bits, except near a sliver's tip (no extrapolation there)
            assert np.percentile(err, 99) < most and err.max() < tol, (side, np.percentile(err, 99), err.max())
        # another lighting: the same map, the new shares
        atlas.update(np.zeros_like(shares))
        img = np.frombuffer(atlas.texture.read(), np.uint8).reshape(2 * height, atlas.plan.size[0], 4)[..., :3]
        assert not _bilinear(img.astype(np.float64), xy).any()
    finally:
        atlas.release()


def _eave_scene() -> Scene:
    wall = quad("wall", (-3, 0, 0), (6, 0, 0), (0, 3, 0), GREY)
    eave = quad("eave", (-3.5, 3, 0), (7, 0, 0), (0, 0, 1.5), GREY)  # facing down, over the wall
    ground = quad("ground", (-6, 0, 6), (12, 0, 0), (0, 0, -12), GREY)
    return Scene("eave", [wall, eave, ground])


@pytest.mark.gl
def test_a_frame_with_the_atlas_is_the_per_vertex_frame(gl_ctx, smooth_probe, monkeypatch):
    from relightviewer.render.view import SceneView

    scene = _eave_scene()
    occ = compute_occlusion(scene.parts, samples=64, max_edge=1.0)  # split down to 1/60 of the diagonal
    cam = OrbitCamera(azimuth=20.0, elevation=15.0, distance=11.0, target=(0, 1.5, 0))
    frames, views = {}, []
    try:
        monkeypatch.setattr(share_atlas, "MIN_DENSITY", 0.0)  # every re-meshed flat part (a cost rule, tested apart)
        for on in (False, True):
            monkeypatch.setattr(share_atlas, "ATLAS_ENABLED", on)
            v = SceneView(gl_ctx, scene, sh_window=None)
            views.append(v)
            v.lighting.set_probe("smooth", smooth_probe)
            assert v.set_occlusion(occ)
            kinds = {gp.part.name: gp.occlusion for gp in v.renderer._parts}
            assert kinds["wall"] == kinds["eave"] == ("atlas" if on else True)
            if on:  # drawn with the original triangles, de-indexed
                assert all(len(gp.mesh.positions) == 3 * len(gp.part.indices) for gp in v.renderer._parts
                           if gp.atlas is not None)  # fmt: skip
            v.render(cam, RenderSettings(), 128, 96)
            frames[on] = v.read_hdr().astype(np.float64)
        ref, got = frames[False], frames[True]
        wall = ref[20:80, 40:90, 0]
        assert wall.max() > 1.2 * wall.min() > 0  # the eave's shadow: the share varies over the wall
        rel = np.abs(got - ref).max(axis=2) / np.maximum(ref.max(axis=2), 1e-3)
        assert np.median(rel) < 2e-3 and np.percentile(rel, 99) < 0.02, (np.median(rel), np.percentile(rel, 99))
    finally:
        for v in views:
            v.release()


@pytest.mark.gl
def test_the_update_pass_writes_the_filled_texels_only_and_the_same_values(gl_ctx, monkeypatch):
    """MASK_EMPTY_TEXELS: the lighting change's pass is depth-tested against a mask of the map's
    empty texels (drawn once): the texels the map fills get exactly the unmasked pass's values, the
    empty ones (which no frame reads) are not drawn — also after a constant half's clear (a clear
    writes the whole half but must leave the mask's depth as it is)."""
    part = _part()
    pos, nrm, uv, idx = subdivide(part.positions, part.normals, part.uvs, part.indices, 0.4)
    shares = np.random.default_rng(3).random((len(pos), 2, 3)).astype(np.float32)
    images = {}
    for masked in (False, True):
        monkeypatch.setattr(share_atlas, "MASK_EMPTY_TEXELS", masked)
        atlas = ShareAtlas(gl_ctx, part, _Transfer(pos, idx), 0.05)
        try:
            w, h = atlas.plan.size
            atlas.texture.write(np.full((2 * h, w, 4), 7, np.uint8).tobytes())  # a sentinel
            constant = shares.copy()
            constant[:, 1] = 0.25  # the back half one share: cleared, not drawn
            atlas.update(constant)
            atlas.update(shares)
            img = np.frombuffer(atlas.texture.read(), np.uint8).reshape(2 * h, w, 4)
            filled = ~(np.frombuffer(atlas.map.read(), np.uint32).reshape(h, w, 4) == 0).all(axis=2)
            images[masked] = (img, np.concatenate([filled, filled]))
        finally:
            atlas.release()
    (plain, filled), (masked, _) = images[False], images[True]
    h = len(filled) // 2
    assert 0.2 < filled.mean() < 0.95  # the map leaves texels empty: the rest of each rectangle
    np.testing.assert_array_equal(masked[filled], plain[filled])
    front, back = masked[:h][~filled[:h]], masked[h:][~filled[h:]]
    assert (front == 7).all()  # never drawn
    assert (back[:, :3] == 64).all()  # the constant half's clear (0.25), then not drawn: the mask survived it
    assert (plain[:h][~filled[:h]] != 7).any()  # the plain full-screen pass does write them


@pytest.mark.gl
def test_a_part_beyond_the_atlas_limits_keeps_its_per_vertex_shares(gl_ctx, monkeypatch):
    """A re-meshed part the atlas cannot hold (ShareAtlas refuses it with a ValueError, e.g. over
    its vertex limit) is drawn as before the atlas: its re-meshed triangles, per-vertex shares."""
    from relightviewer.render.meshes import upload_part

    scene = _eave_scene()
    occ = compute_occlusion(scene.parts, samples=64, max_edge=1.0)
    wall = scene.parts[0]
    monkeypatch.setattr(share_atlas, "MIN_DENSITY", 0.0)
    monkeypatch.setattr(share_atlas, "ATLAS_ENABLED", True)
    gp = upload_part(gl_ctx, wall, occ.parts["wall"])
    try:
        assert gp.atlas is not None and gp.occlusion == "atlas"
    finally:
        gp.release()

    def refuse(*args, **kwargs):
        raise ValueError("the re-meshed part has too many vertices for a share atlas")

    monkeypatch.setattr(share_atlas, "ShareAtlas", refuse)
    gp = upload_part(gl_ctx, wall, occ.parts["wall"])
    try:
        assert gp.atlas is None and gp.occlusion is True
        assert len(gp.mesh.positions) == len(occ.parts["wall"].positions)  # the re-meshed vertices
    finally:
        gp.release()
