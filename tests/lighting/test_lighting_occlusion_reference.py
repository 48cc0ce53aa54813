"""The fast visibility refinement (relightviewer.lighting.occlusion.visibility: cell-major arrays,
chunks of points in threads, the finest level worked out only where it can differ, rays skipped
where they cannot count, cast in batches) against a plain per-point reference of the same rule,
with the same ray engine: the bits and refined pairs are equal, at 1, 2 and 3 levels."""

from __future__ import annotations

import numpy as np
import pytest

import relightviewer.lighting.occlusion as occlusion
from relightviewer.lighting.occlusion import direction_levels, pack_bits, visibility


def _scene():
    """An eave over a wall on a ground strip, and a closed box standing on the ground."""
    import trimesh

    quads = [  # (corners counter-clockwise)
        [[-3, 0, 3], [3, 0, 3], [3, 0, 0], [-3, 0, 0]],  # ground
        [[-3, 0, 0], [3, 0, 0], [3, 3, 0], [-3, 3, 0]],  # wall
        [[-3, 3, 0], [3, 3, 0], [3, 3, 1.5], [-3, 3, 1.5]],  # eave
    ]
    verts = [np.asarray(q, np.float64) for q in quads]
    tris = [np.array([[0, 1, 2], [0, 2, 3]]) + 4 * i for i in range(len(quads))]
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    verts.append(np.asarray(box.vertices) + [1.5, 0.5, 2.0])
    tris.append(np.asarray(box.faces) + 4 * len(quads))
    return np.concatenate(verts), np.concatenate(tris)


def _points(rng, n=48):
    """Points under the eave (wall, ground, eave underside), on the box and in the open, with
    their surfaces' normals and tilted ones (cells the tangent plane cuts, grazing rays)."""
    pts, nrm = [], []
    for _ in range(n):
        kind = rng.integers(5)
        if kind == 0:
            p, m = [rng.uniform(-2.5, 2.5), rng.uniform(0.2, 2.9), 0.0], [0, 0, 1]
        elif kind == 1:
            p, m = [rng.uniform(-2.5, 2.5), 0.0, rng.uniform(0.1, 2.8)], [0, 1, 0]
        elif kind == 2:
            p, m = [rng.uniform(-2.5, 2.5), 3.0, rng.uniform(0.1, 1.4)], [0, -1, 0]
        elif kind == 3:  # the box's top (its back side inside: closed)
            p, m = [1.5 + rng.uniform(-0.4, 0.4), 1.0, 2.0 + rng.uniform(-0.4, 0.4)], [0, 1, 0]
        else:  # the box's side facing the wall
            p, m = [1.5 + rng.uniform(-0.4, 0.4), rng.uniform(0.1, 0.9), 1.5], [0, 0, -1]
        m = np.asarray(m, float)
        if rng.random() < 0.5:  # tilted: the level-0 cells near the tangent plane are cut
            m = m + rng.normal(0.0, 0.3, 3)
        pts.append(p)
        nrm.append(m / np.linalg.norm(m))
    return np.asarray(pts, float), np.asarray(nrm, float)


def _reference(caster, points, normals, levels):
    """The rule of :func:`visibility`'s docstring, one point at a time (numpy over its cells)."""
    tree = direction_levels(256, levels)
    count = len(tree.dirs[0])
    probe = np.zeros(count, bool)
    probe[:: count // occlusion.PROBE_RAYS] = True
    bits, refined, rays = [], [], [0]

    def cast(p, back, level, cells):  # open: the rays from p's side ``back`` (per cell) escape
        rays[0] += len(cells)
        return ~caster.hits(np.full(len(cells), p), back, level, cells)

    def boundary(vis, back, nb):
        return ((vis[nb] != vis[:, None]) & (back[nb] == back[:, None])).any(axis=1)

    for p, n in enumerate(normals):
        back0 = n @ tree.dirs[0].T < 0.0
        open0 = np.zeros(count, bool)
        first = np.nonzero(probe)[0]
        open0[first] = cast(p, back0[first], 0, first)
        closed = back0 & bool(np.all(~open0[first] | ~back0[first]) and back0[first].any())
        rest = np.nonzero(~probe & ~closed)[0]
        open0[rest] = cast(p, back0[rest], 0, rest)
        bits.append(open0)
        if not levels:
            continue
        edge = boundary(open0, back0, tree.neighbours[0])
        w = np.abs(n @ tree.dirs[0].T)
        ratio = max((w * (edge & side)).sum() / max((w * (open0 & side)).sum(), 1e-9 * w.sum())
                    for side in (~back0, back0))  # fmt: skip
        if not ratio > occlusion.REFINE_RATIO:
            continue
        vis, back = open0, back0
        for k in range(1, levels):
            parent = tree.parent[k]
            back = n @ tree.dirs[k].T < 0.0
            vis = vis[parent].copy()
            cells = np.nonzero(edge[parent])[0]
            vis[cells] = cast(p, back[cells], k, cells)
            edge = boundary(vis, back, tree.neighbours[k])
        # the finest level: a silhouette cell's children cast, the others inherit its bit; a
        # child on the other side than its level-0 cell weighs nothing (not kept)
        side = n @ tree.dirs[levels].T < 0.0
        weighs = side == back0[tree.root]
        value = vis[tree.parent[levels]].copy()
        cells = np.nonzero(weighs & edge[tree.parent[levels]])[0]
        value[cells] = cast(p, side[cells], levels, cells)
        refined += [(p, j) for j in np.nonzero(weighs & (value != open0[tree.root]))[0]]
    return pack_bits(np.asarray(bits)), np.asarray(refined, np.int64).reshape(-1, 2), rays[0]


@pytest.mark.parametrize("levels, ratio", [(1, 0.0), (2, 0.0), (2, 0.5), (3, 0.0)])
def test_the_fast_refinement_gives_the_reference_bits_and_pairs(monkeypatch, levels, ratio):
    monkeypatch.setattr(occlusion, "REFINE_RATIO", ratio)
    verts, tris = _scene()
    points, normals = _points(np.random.default_rng(7))
    monkeypatch.setattr(occlusion, "_CHUNK_POINTS", 7)  # several chunks, in threads, a short last one
    monkeypatch.setattr(occlusion, "_MIN_CHUNK_POINTS", 4)
    monkeypatch.setattr(occlusion, "_RAY_BATCH", 97)  # Embree's batches: several a call, a short last one
    fast = visibility(points, normals, verts, tris, offset=1e-4, levels=levels)
    tree = direction_levels(256, levels)
    caster = occlusion._Caster(verts, tris, points, normals, 1e-4, tree.dirs)
    bits, refined, rays = _reference(caster, points, normals, levels)
    np.testing.assert_array_equal(fast.bits, bits)
    assert len(refined) > 50  # the eave's silhouette: something to refine
    np.testing.assert_array_equal(fast.refined.astype(np.int64), refined)
    assert fast.refined.dtype == np.uint32
    assert fast.rays == rays  # no ray cast twice, none that cannot count
