"""The model's occlusion of its own environment (relightviewer.lighting.occlusion), against
analytic view factors and an independent Monte Carlo estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.diffuse.sh import sh_basis
from relightviewer.errors import InputError
from relightviewer.lighting.occlusion import (
    BAND_FACTORS,
    blocked_transfer,
    compute_occlusion,
    mesh_digest,
    occlusion_factor,
    scene_occlusion,
    sh_rotation,
    subdivide,
)  # fmt: skip
from relightviewer.lighting.probes import yaw_matrix
from relightviewer.scene.model import Part


def quad(name, corners, normal, focus=True) -> Part:
    """A two-triangle part with corners (4, 3) in counter-clockwise order about ``normal``."""
    c = np.asarray(corners, np.float32)
    return Part(name, c, np.tile(np.asarray(normal, np.float32), (4, 1)), np.zeros((4, 2), np.float32),
                np.array([[0, 1, 2], [0, 2, 3]], np.uint32), focus=focus)  # fmt: skip


def wall_scene(height=4.0, length=40.0, depth=8.0):
    """A ground strip (y = 0, z in [0, depth]) and a wall of ``height`` along x at z = 0 facing +z."""
    half = length / 2
    ground = quad("ground", [[-half, 0, depth], [half, 0, depth], [half, 0, 0], [-half, 0, 0]], [0, 1, 0], False)
    wall = quad("wall", [[-half, 0, 0], [half, 0, 0], [half, height, 0], [-half, height, 0]], [0, 0, 1])
    return [ground, wall]


def wall_view_factor(d, height):
    """Cosine-weighted share of a horizontal point's sky blocked by an infinite wall of
    ``height`` at distance ``d`` (2-D view factor (sin φ2 − sin φ1) / 2)."""
    return 0.5 * (1.0 - d / math.hypot(d, height))


def test_nothing_in_the_way_blocks_nothing_and_a_roof_blocks_the_whole_lobe():
    roof = np.array([[-50, 1, -50], [50, 1, -50], [50, 1, 50], [-50, 1, 50]], float)
    tri = np.array([[0, 2, 1], [0, 3, 2]])
    pts, up = np.zeros((1, 3)), np.array([[0.0, 1.0, 0.0]])
    d, _, _ = blocked_transfer(pts, up, roof, tri, offset=1e-3)
    full = BAND_FACTORS * sh_basis(up[0])  # the clamped cosine's own SH: ∫ max(0, n·ω) Y_k dω
    np.testing.assert_allclose(d[0, 0], full, atol=0.03)  # front: everything above is roof
    assert np.all(d[0, 1] == 0.0)  # back: nothing below the point
    d, _, _ = blocked_transfer(pts, up, roof - [0, 2, 0], tri, offset=1e-3)  # the plane below
    assert np.all(d[0, 0] == 0.0)
    np.testing.assert_allclose(d[0, 1], BAND_FACTORS * sh_basis(-up[0]), atol=0.03)


def test_ground_next_to_a_wall_loses_the_analytic_view_factor():
    parts = wall_scene()
    occ = compute_occlusion(parts, max_edge=0.5)
    g = occ.parts["ground"]
    constant = np.zeros((9, 3))
    constant[0] = math.pi / sh_basis(np.array([0.0, 1.0, 0.0]))[0]  # E = π everywhere: radiance 1
    factor = occlusion_factor(constant, g.blocked[:, 0], g.normals)[:, 0]
    middle = np.abs(g.positions[:, 0]) < 1.0  # far from the wall's ends: the infinite wall
    for dist in (0.5, 1.0, 2.0, 4.0):
        sel = middle & (np.abs(g.positions[:, 2] - dist) < 1e-3)
        assert sel.any()
        expected = 1.0 - wall_view_factor(dist, 4.0)
        np.testing.assert_allclose(factor[sel], expected, atol=0.015)
    # the wall's own base sees the ground as the lower half of its lobe
    w = occ.parts["wall"]
    base = (np.abs(w.positions[:, 0]) < 1.0) & (w.positions[:, 1] < 1e-3)
    assert base.any()
    wf = occlusion_factor(constant, w.blocked[:, 0], w.normals)[:, 0]
    np.testing.assert_allclose(wf[base], 0.5, atol=0.02)


def test_blocked_transfer_matches_an_independent_monte_carlo():
    # a point in the corner of a box-shaped niche, under a coloured smooth sky
    parts = wall_scene(height=3.0)
    side = quad("side", [[2, 0, 0], [2, 0, 5], [2, 3, 5], [2, 3, 0]], [-1, 0, 0])
    parts.append(side)
    occ = compute_occlusion(parts, samples=256, max_edge=1.0)
    verts = np.concatenate([p.positions for p in parts]).astype(np.float64)
    offs = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    tris = np.concatenate([p.indices.astype(np.int64) + o for p, o in zip(parts, offs)])
    point = np.array([[1.0, 0.0, 1.0]])
    up = np.array([[0.0, 1.0, 0.0]])
    d, _, _ = blocked_transfer(point, up, verts, tris, samples=256, offset=1e-4)
    # Monte Carlo: uniform directions on the hemisphere, trimesh's own intersector, other rays
    import trimesh

    rng = np.random.default_rng(7)
    w = rng.normal(size=(20000, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    w[:, 1] = np.abs(w[:, 1])
    mesh = trimesh.Trimesh(verts, tris, process=False)
    hit = mesh.ray.intersects_any(np.repeat(point + [0, 1e-4, 0], len(w), 0), w)
    mc = (2 * math.pi / len(w)) * ((hit * w[:, 1])[:, None] * sh_basis(w)).sum(axis=0)
    np.testing.assert_allclose(d[0, 0], mc, atol=0.03)
    vertices = sum(len(p.positions) for p in occ.parts.values())
    # 8 probe rays per vertex and side, 256 more where not all of them hit
    assert 2 * 8 * vertices < occ.rays <= 2 * (8 + 256) * vertices


def test_sh_rotation_rotates_the_function():
    rng = np.random.default_rng(3)
    c = rng.normal(size=(9, 3))
    w = rng.normal(size=(50, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    for yaw in (0.0, 37.0, -120.0, 180.0):
        r = yaw_matrix(yaw)
        np.testing.assert_allclose(sh_basis(w) @ (sh_rotation(r) @ c), sh_basis(w @ r.T) @ c, atol=1e-10)


def test_subdivide_bounds_edges_and_keeps_the_surface():
    p = wall_scene()[1]
    pos, nrm, uv, idx = subdivide(p.positions, p.normals, p.uvs, p.indices, 0.7)
    tri = pos[idx.astype(np.int64)]
    edges = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2)
    assert edges.max() <= 0.7
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert area == pytest.approx(40.0 * 4.0, rel=1e-5)
    np.testing.assert_allclose(nrm, np.tile([0, 0, 1], (len(nrm), 1)), atol=1e-6)
    assert len(np.unique(pos, axis=0)) == len(pos)  # shared vertices, not a soup
    with pytest.raises(InputError):
        subdivide(p.positions, p.normals, p.uvs, p.indices, float("nan"))


def test_cached_by_the_mesh_and_nothing_else():
    parts = wall_scene(length=6.0, depth=3.0)
    a = scene_occlusion(parts, samples=16)
    assert scene_occlusion(parts, samples=16) is a  # same meshes: not computed again
    moved = wall_scene(length=6.0, depth=3.0, height=3.0)
    assert mesh_digest(moved) != a.key and scene_occlusion(moved, samples=16) is not a


def test_a_model_opened_again_is_occluded_from_the_disk_cache(tmp_path, monkeypatch):
    import relightviewer.lighting.occlusion as occlusion

    monkeypatch.setenv(occlusion.CACHE_ENV, str(tmp_path / "cache"))
    parts = wall_scene(length=5.0, depth=2.0, height=2.5)
    first = scene_occlusion(parts, samples=8)
    files = list((tmp_path / "cache" / "occlusion").iterdir())
    assert len(files) == 1 and files[0].name.endswith(f"{first.key}-8.npz")
    occlusion._CACHE.clear()  # a new process: only the disk holds it

    def no_compute(*args, **kwargs):
        raise AssertionError("computed again")

    monkeypatch.setattr(occlusion, "compute_occlusion", no_compute)
    again = scene_occlusion(parts, samples=8)
    assert again is not first and again.key == first.key and again.rays == first.rays
    for name, t in first.parts.items():
        np.testing.assert_array_equal(again.parts[name].blocked, t.blocked)
        np.testing.assert_array_equal(again.parts[name].indices, t.indices)
    files[0].write_bytes(b"not an npz")  # a damaged file is computed again, not an error
    occlusion._CACHE.clear()
    monkeypatch.undo()
    monkeypatch.setenv(occlusion.CACHE_ENV, str(tmp_path / "cache"))
    assert scene_occlusion(parts, samples=8).key == first.key
    monkeypatch.setenv(occlusion.CACHE_ENV, "off")
    assert occlusion.cache_dir() is None
