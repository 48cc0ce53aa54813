"""The model's occlusion of its own environment (relightviewer.lighting.occlusion), against
analytic view factors and an independent Monte Carlo estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.lighting.occlusion import (
    compute_occlusion,
    mesh_digest,
    occlusion_factor,
    pack_bits,
    ray_count,
    ray_directions,
    ray_radiance,
    scene_occlusion,
    subdivide,
    unpack_bits,
    visibility_bits,
)  # fmt: skip
from relightviewer.lighting.probes import yaw_matrix
from relightviewer.probe.layouts import cube_directions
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


def _white(count):
    return np.ones((count, 3))


def test_nothing_in_the_way_blocks_nothing_and_a_roof_blocks_the_whole_lobe():
    # wide enough for the grazing rays (the lowest is 0.19° above the horizon): the front side's
    # rays are all cast (only a back side whose first rays all hit is taken as closed)
    roof = np.array([[-2000, 1, -2000], [2000, 1, -2000], [2000, 1, 2000], [-2000, 1, 2000]], float)
    tri = np.array([[0, 2, 1], [0, 3, 2]])
    pts, up = np.zeros((1, 3)), np.array([[0.0, 1.0, 0.0]])
    bits, _, _ = visibility_bits(pts, up, roof, tri, offset=1e-3)
    open_ = unpack_bits(bits)[0]
    above = ray_directions(256)[:, 1] > 0
    assert not open_[above].any() and open_[~above].all()  # the roof: everything above is blocked
    assert occlusion_factor(_white(256), bits, up)[0, 0] == 0.0
    assert occlusion_factor(_white(256), bits, -up)[0, 0] == 1.0  # the side below sees it all
    bits, _, _ = visibility_bits(pts, up, roof - [0, 2, 0], tri, offset=1e-3)  # the plane below
    assert occlusion_factor(_white(256), bits, up)[0, 0] == 1.0
    assert occlusion_factor(_white(256), bits, -up)[0, 0] == 0.0


def test_bits_pack_and_ray_counts():
    rng = np.random.default_rng(0)
    a = rng.random((7, 96)) > 0.5
    w = pack_bits(a)
    assert w.shape == (7, 3) and w.dtype == np.uint32
    assert np.array_equal(unpack_bits(w), a)
    assert int(w[0, 0]) & 1 == int(a[0, 0]) and (int(w[0, 1]) >> 5) & 1 == int(a[0, 37])
    assert [ray_count(n) for n in (1, 32, 33, 200, 256, 4096)] == [32, 32, 64, 224, 256, 256]
    with pytest.raises(InputError):
        ray_count(0)
    d = ray_directions(256)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert abs(d.mean(axis=0)).max() < 0.01  # spread over the whole sphere


def test_ground_next_to_a_wall_loses_the_analytic_view_factor():
    parts = wall_scene()
    occ = compute_occlusion(parts, max_edge=0.5)
    g = occ.parts["ground"]
    factor = occlusion_factor(_white(g.rays), g.visibility, g.normals)[:, 0]  # L = 1 everywhere
    middle = np.abs(g.positions[:, 0]) < 1.0  # far from the wall's ends: the infinite wall
    for dist in (0.5, 1.0, 2.0, 4.0):
        sel = middle & (np.abs(g.positions[:, 2] - dist) < 1e-3)
        assert sel.any()
        expected = 1.0 - wall_view_factor(dist, 4.0)
        np.testing.assert_allclose(factor[sel], expected, atol=0.02)
    # the wall's own base sees the ground as the lower half of its lobe
    w = occ.parts["wall"]
    base = (np.abs(w.positions[:, 0]) < 1.0) & (w.positions[:, 1] < 1e-3)
    assert base.any()
    wf = occlusion_factor(_white(w.rays), w.visibility, w.normals)[:, 0]
    np.testing.assert_allclose(wf[base], 0.5, atol=0.03)


def _sky(d):
    """A coloured sky, brighter towards +Y and +X (any positive function of direction)."""
    return np.stack([1.0 + 0.8 * d[..., 1] + 0.3 * d[..., 0], 1.0 + 0.5 * d[..., 1], 1.2 - 0.2 * d[..., 2]], -1)


def test_open_share_matches_an_independent_monte_carlo_under_a_coloured_sky():
    # a point in the corner of a box-shaped niche
    parts = wall_scene(height=3.0)
    side = quad("side", [[2, 0, 0], [2, 0, 5], [2, 3, 5], [2, 3, 0]], [-1, 0, 0])
    parts.append(side)
    verts = np.concatenate([p.positions for p in parts]).astype(np.float64)
    offs = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    tris = np.concatenate([p.indices.astype(np.int64) + o for p, o in zip(parts, offs)])
    point = np.array([[1.0, 0.0, 1.0]])
    up = np.array([[0.0, 1.0, 0.0]])
    bits, _, _ = visibility_bits(point, up, verts, tris, offset=1e-4)
    cube = _sky(cube_directions(32)).astype(np.float32)
    ours = occlusion_factor(ray_radiance(cube), bits, up)[0]
    # Monte Carlo: uniform directions on the hemisphere, trimesh's own intersector, other rays
    import trimesh

    rng = np.random.default_rng(7)
    w = rng.normal(size=(40000, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    w[:, 1] = np.abs(w[:, 1])
    mesh = trimesh.Trimesh(verts, tris, process=False)
    hit = mesh.ray.intersects_any(np.repeat(point + [0, 1e-4, 0], len(w), 0), w)
    lw = _sky(w) * w[:, 1:2]
    mc = (lw * ~hit[:, None]).sum(axis=0) / lw.sum(axis=0)
    np.testing.assert_allclose(ours, mc, atol=0.02)


def test_ray_radiance_averages_cells_and_follows_the_rotation():
    cube = _sky(cube_directions(64)).astype(np.float32)
    d = ray_directions(256)
    np.testing.assert_allclose(ray_radiance(cube), _sky(d), atol=0.06)  # a smooth sky: ~its value
    assert abs(ray_radiance(cube).mean(axis=0) - _sky(d).mean(axis=0)).max() < 0.01
    r = yaw_matrix(90.0)  # world -> probe, as u_env_rot
    np.testing.assert_allclose(ray_radiance(cube, r), _sky(d @ r.T), atol=0.06)
    const = np.full((6, 8, 8, 3), 2.0, np.float32)  # cells smaller than a texel still get a value
    np.testing.assert_allclose(ray_radiance(const, None, 256), 2.0)


def test_a_closed_box_inside_is_wholly_blocked_with_few_rays():
    import trimesh

    box = trimesh.creation.box(extents=(2, 2, 2))
    pts = np.array([[0.0, 0.0, 1.0]])
    n = np.array([[0.0, 0.0, 1.0]])  # on the top face... of z: front outside, back inside
    bits, _, rays = visibility_bits(pts, n, box.vertices, box.faces, offset=1e-3)
    open_ = unpack_bits(bits)[0]
    outward = ray_directions(256) @ n[0] > 0
    assert open_[outward].all() and not open_[~outward].any()
    assert rays < 256  # the inside's rays past the probe rays were not cast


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
    assert len(files) == 1 and files[0].name.endswith(f"{first.key}-32.npz")
    occlusion._CACHE.clear()  # a new process: only the disk holds it

    def no_compute(*args, **kwargs):
        raise AssertionError("computed again")

    monkeypatch.setattr(occlusion, "compute_occlusion", no_compute)
    again = scene_occlusion(parts, samples=8)
    assert again is not first and again.key == first.key and again.rays == first.rays
    for name, t in first.parts.items():
        np.testing.assert_array_equal(again.parts[name].visibility, t.visibility)
        np.testing.assert_array_equal(again.parts[name].indices, t.indices)
    files[0].write_bytes(b"not an npz")  # a damaged file is computed again, not an error
    occlusion._CACHE.clear()
    monkeypatch.undo()
    monkeypatch.setenv(occlusion.CACHE_ENV, str(tmp_path / "cache"))
    assert scene_occlusion(parts, samples=8).key == first.key
    monkeypatch.setenv(occlusion.CACHE_ENV, "off")
    assert occlusion.cache_dir() is None


def test_other_code_computes_again_and_replaces_its_cache_file(tmp_path, monkeypatch):
    import relightviewer.lighting.memo as memo
    import relightviewer.lighting.occlusion as occlusion

    monkeypatch.setenv(occlusion.CACHE_ENV, str(tmp_path / "cache"))
    parts = wall_scene(length=4.0, depth=2.0, height=2.0)
    occlusion._CACHE.clear()
    scene_occlusion(parts, samples=8)
    before = sorted(p.name for p in (tmp_path / "cache" / "occlusion").iterdir())
    calls = {"n": 0}
    compute = occlusion.compute_occlusion

    def counted(*args, **kwargs):
        calls["n"] += 1
        return compute(*args, **kwargs)

    monkeypatch.setattr(occlusion, "compute_occlusion", counted)
    monkeypatch.setattr(memo, "_FINGERPRINT", ["an edited package"])
    occlusion._CACHE.clear()
    scene_occlusion(parts, samples=8)
    after = sorted(p.name for p in (tmp_path / "cache" / "occlusion").iterdir())
    assert calls["n"] == 1  # not read from the other version's file
    assert len(before) == len(after) == 1 and before != after  # ... which it replaced
    occlusion._CACHE.clear()


def _t_junctions(positions, indices) -> int:
    """How many (edge, vertex) pairs have the vertex strictly inside the triangle edge."""
    from scipy.spatial import cKDTree

    p = np.asarray(positions, np.float64)
    tri = np.asarray(indices, np.int64).reshape(-1, 3)
    edges = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1), axis=0)
    a, b = p[edges[:, 0]], p[edges[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    tree = cKDTree(p)
    found = 0
    for e, near in enumerate(tree.query_ball_point((a + b) / 2, length / 2 * (1 - 1e-6))):
        for v in near:
            t = np.dot(p[v] - a[e], b[e] - a[e]) / length[e] ** 2
            off = np.linalg.norm(p[v] - (a[e] + t * (b[e] - a[e])))
            found += int(1e-6 < t < 1 - 1e-6 and off < 1e-6 * length[e])
    return found


def test_the_re_meshed_parts_have_no_t_junctions_so_the_share_has_no_seam():
    # an eave over a wall: the wall is split finely under the eave's shadow line, coarsely
    # elsewhere; subdivide's triangles of two sizes meet too (the ground strip is 3x coarser).
    # A vertex in the middle of a neighbour's edge would carry its own share while the
    # neighbour interpolates its edge's ends there: a seam along every such edge.
    parts = wall_scene(height=3.0, length=6.0, depth=3.0)
    parts.append(quad("eave", [[-3, 3, 0], [3, 3, 0], [3, 3, 1.5], [-3, 3, 1.5]], [0, -1, 0]))
    occ = compute_occlusion(parts, max_edge=2.0, min_edge=0.1)  # (the code before had 2 on the wall)
    assert len(occ.parts["wall"].positions) > 25  # split under the eave beyond subdivide's 5 x 5 grid
    for name, t in occ.parts.items():
        assert _t_junctions(t.positions, t.indices) == 0, name
        tri = t.positions[t.indices.astype(np.int64)]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        assert area.min() > 0 and area.sum() == pytest.approx({"ground": 18.0, "wall": 18.0, "eave": 9.0}[name])


def test_the_ground_is_coarse_only_far_from_the_model():
    # a 2 x 2 wall on a 40 x 40 ground: near the wall (GROUND_NEAR_REACH of the wall's diagonal
    # around its bounds) the ground keeps 3x the wall's edges, beyond it GROUND_FAR_SCALE times,
    # and the two sizes meet without T-junctions.
    from relightviewer.lighting import occlusion

    ground = quad("ground", [[-20, 0, 20], [20, 0, 20], [20, 0, -20], [-20, 0, -20]], [0, 1, 0], False)
    wall = quad("wall", [[-1, 0, 0], [1, 0, 0], [1, 2, 0], [-1, 2, 0]], [0, 0, 1])
    edge = 0.5
    t = compute_occlusion([ground, wall], max_edge=edge, min_edge=edge).parts["ground"]
    tri = t.positions[t.indices.astype(np.int64)].astype(np.float64)
    longest = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=2).max(axis=1)
    centre = tri.mean(axis=1)
    reach = occlusion.GROUND_NEAR_REACH * math.hypot(2.0, 2.0)
    near = (np.abs(centre[:, 0]) < 1 + reach) & (np.abs(centre[:, 2]) < reach)
    assert near.any() and (~near).any()
    assert longest[near].max() <= 3 * edge * (1 + 1e-5)
    assert longest[~near].max() <= occlusion.GROUND_FAR_SCALE * edge * (1 + 1e-5)
    assert longest[~near].max() > 3 * edge * 1.5  # coarser than near the wall
    assert _t_junctions(t.positions, t.indices) == 0
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert area.min() > 0 and area.sum() == pytest.approx(1600.0)


def test_refined_directions_find_a_softbox_at_the_eaves_shadow_line():
    # a point on a wall under an eave; a 4° softbox 500x the sky's radiance just where the eave's
    # silhouette crosses it.  The level-0 cells (~13°) see it all or not at all; two refinement
    # levels (~3°) follow the line.  Truth: 30 000 rays over the hemisphere, the analytic source.
    import trimesh

    from relightviewer.lighting.occlusion import visibility

    parts = wall_scene(height=3.0, length=6.0, depth=3.0)
    parts.append(quad("eave", [[-3, 3, 0], [3, 3, 0], [3, 3, 1.5], [-3, 3, 1.5]], [0, -1, 0]))
    verts = np.concatenate([p.positions for p in parts]).astype(np.float64)
    offs = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    tris = np.concatenate([p.indices.astype(np.int64) + o for p, o in zip(parts, offs)])
    point, n = np.array([[0.0, 2.0, 1e-3]]), np.array([[0.0, 0.0, 1.0]])
    w = ray_directions(60000)
    w = w[w @ n[0] > 0]
    hit = trimesh.Trimesh(verts, tris, process=False).ray.intersects_any(np.repeat(point + 1e-4 * n, len(w), 0), w)
    coarse = visibility(point, n, verts, tris, offset=1e-4, levels=0)
    fine = visibility(point, n, verts, tris, offset=1e-4, levels=2)
    assert len(fine.refined) and fine.rays > coarse.rays
    for elevation, azimuth in ((33.0, 7.0), (35.0, 0.0)):
        e, a = np.radians(elevation), np.radians(azimuth)
        spot = np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])

        def env(d, spot=spot):
            return 0.05 + 500.0 * (d @ spot > np.cos(np.radians(4.0)))[..., None] * np.ones(3)

        lw = env(w)[:, 0] * (w @ n[0])
        truth = (lw * ~hit).sum() / lw.sum()
        cube = env(cube_directions(128)).astype(np.float32)
        f0 = occlusion_factor(ray_radiance(cube, None, 256), coarse.bits, n)[0, 0]
        f2 = occlusion_factor(ray_radiance(cube, None, 256, 2), fine.bits, n, fine.refined, 2)[0, 0]
        assert abs(f2 - truth) < 0.08 * truth, (elevation, azimuth, f2, truth)  # the disk on a 128² cube
        assert abs(f0 - truth) > 3 * abs(f2 - truth), (elevation, azimuth, f0, truth)


def test_a_convex_model_sees_all_its_sky_at_every_refinement_level():
    # a box: the finest cells of a level-0 cell the tangent plane cuts inherit a bit cast from
    # the cell centre's side; counted on the other side they darkened the sphere of
    # benchmarks/bench_reference.py by 0.2 %
    from relightviewer.lighting.occlusion import OpenShares, direction_levels

    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], np.float32)
    faces = {"+x": [4, 6, 7, 5], "-x": [0, 1, 3, 2], "+y": [2, 3, 7, 6], "-y": [0, 4, 5, 1], "+z": [1, 5, 7, 3],
             "-z": [0, 2, 6, 4]}  # fmt: skip
    axis = {"x": np.array([1, 0, 0]), "y": np.array([0, 1, 0]), "z": np.array([0, 0, 1])}
    parts = [quad(name, c[idx], axis[name[1]] * (1 if name[0] == "+" else -1)) for name, idx in faces.items()]
    rng = np.random.default_rng(3)
    for levels in (0, 2):
        for t in compute_occlusion(parts, max_edge=0.7, levels=levels).parts.values():
            radiance = rng.random((direction_levels(t.rays, levels).fine, 3)) ** 4
            shares = OpenShares(t)(radiance)
            np.testing.assert_allclose(shares[:, 0], 1.0, atol=1e-6)  # outside: nothing in the way
            np.testing.assert_allclose(shares[:, 1], 0.0, atol=1e-6)  # inside: all blocked
            ref = occlusion_factor(radiance, t.visibility, t.normals, t.refined, levels)
            np.testing.assert_allclose(ref, 1.0, atol=1e-12)


def test_refined_occlusion_has_its_own_cache_file_and_reads_back(tmp_path, monkeypatch):
    import relightviewer.lighting.occlusion as occlusion

    monkeypatch.setenv(occlusion.CACHE_ENV, str(tmp_path / "cache"))
    parts = wall_scene(length=5.0, depth=2.0, height=2.5)
    occlusion._CACHE.clear()
    coarse = scene_occlusion(parts, samples=64)
    fine = scene_occlusion(parts, samples=64, levels=2)
    assert fine is not coarse and {t.levels for t in fine.parts.values()} == {2}
    names = sorted(p.name for p in (tmp_path / "cache" / "occlusion").iterdir())
    assert len(names) == 2 and names[0].endswith(f"{coarse.key}-64-L2.npz") and names[1].endswith("-64.npz")
    occlusion._CACHE.clear()
    again = scene_occlusion(parts, samples=64, levels=2)
    assert again is not fine and again.rays == fine.rays
    for name, t in fine.parts.items():
        assert len(t.refined) == len(again.parts[name].refined) and again.parts[name].levels == 2
        np.testing.assert_array_equal(again.parts[name].refined, t.refined)
    occlusion._CACHE.clear()
    with pytest.raises(InputError):
        compute_occlusion(parts, levels=5)


def test_one_ray_scene_serves_every_re_mesh_level(monkeypatch):
    # compute_occlusion casts each split level's new vertices against the same triangles: the
    # Embree scene (or trimesh's intersector) is built once, not once a level
    import relightviewer.lighting.occlusion as occlusion

    built, levels = [], []
    intersector, visibility = occlusion._intersector, occlusion.visibility
    monkeypatch.setattr(occlusion, "_intersector", lambda *a: built.append(a) or intersector(*a))
    monkeypatch.setattr(occlusion, "visibility", lambda *a, **k: levels.append(len(a[0])) or visibility(*a, **k))
    parts = wall_scene(height=3.0, length=6.0, depth=3.0)
    parts.append(quad("eave", [[-3, 3, 0], [3, 3, 0], [3, 3, 1.5], [-3, 3, 1.5]], [0, -1, 0]))
    occ = compute_occlusion(parts, levels=2, max_edge=2.0, min_edge=0.3)
    assert len(levels) >= 2 and all(levels)  # split levels with new vertices to cast from
    assert len(built) == 1
    assert sum(len(t.refined) for t in occ.parts.values()) > 0
