"""The model's occlusion of its own environment, precomputed once per mesh (GL-free).

Precomputed visibility for diffuse surfaces, in the form the renderer needs to *scale* whatever
diffuse model the lighting session chose (SH9, the exact irradiance cube, a given diffuse probe).
The environment is cut into ``R`` cells around fixed **world** directions ``ω_r`` (a Fibonacci
sphere, :func:`ray_directions`); every vertex ``x`` with normal ``n`` stores one bit per direction,

    V_r(x) = 1  where the ray from ``x`` towards ``ω_r`` escapes the scene (every part, the ground
                included), cast from the side of the surface that ``ω_r`` faces (a back side
                whose first rays all hit — a closed building's inside — is taken as closed),

``R / 32`` words (``R`` ≤ 256).  With ``L_r`` the environment's mean radiance over cell ``r``
(:func:`ray_radiance`, world axes: the probe's rotation is applied there, so it recomputes nothing
here) the diffuse light of the side ``s·n`` drawn is scaled by the open share
(:func:`occlusion_factor`)

    f = Σ_r V_r · max(0, s·n·ω_r) · L_r  /  Σ_r max(0, s·n·ω_r) · L_r ,

the same ray pattern for the blocked and the unblocked integral: a vertex that sees its whole
hemisphere is exactly 1, and ``f`` is in [0, 1] by construction (direct light only: the light the
model reflects onto itself is not added).  ``f`` depends on the lighting and its rotation, not on
the camera: the renderer computes both sides' values per vertex when those change
(:class:`relightviewer.render.meshes.GpuPart`) and the shader picks the side the eye sees.
Unlike an order-2 SH transfer (Sloan, Kautz & Snyder 2002) — whose smooth environment puts a
softbox or a bright sky patch ~90° from where it is, so the walls under an eave got the light the
eave blocks — the cells are ~13° (256) apart, so a compact bright source is blocked where the
path tracer blocks it (benchmarks/reference.md).

Refinement (``levels``, :data:`OCCLUSION_LEVELS`: off in the library, the viewer's second job,
``relightviewer render``'s default).  A 13° cell is all-or-nothing:
where a softbox a few degrees wide sits in a cell the eave's silhouette crosses, the wall below
gets all of it or none (studio_small_03 / house1: p90 37 % against the path tracer).  With
``levels`` = :data:`REFINE_LEVELS` each level-0 cell has ~16 finer cells ``j`` (a Fibonacci
sphere of 4096, :func:`direction_levels`); where a vertex's bit differs from a neighbouring
cell's, the children are cast, level by level (:func:`visibility`), and the finest cells whose
visibility differs from their level-0 cell's are kept (``PartTransfer.refined``).  The share is
then summed over the finest cells with their own cosine,

    f = Σ_j V_j max(0, s·n·ω_j) L_j  /  Σ_j max(0, s·n·ω_j) L_j ,

(:func:`occlusion_factor`; :class:`OpenShares` evaluates it from first moments per level-0
cell, exactly).  The cosine matters as much as the visibility: the level-0 cell's cosine alone
leaves the dark walls 12 % low.

Rays are cast with trimesh, through Intel Embree (``embreex``, its any-hit occlusion query) where
installed.  Long triangles are first split (midpoints, attributes interpolated) until no edge is
longer than ``max_edge``, then split further, level by level, where their corners' bits differ
(:func:`compute_occlusion`): the occlusion under eaves varies over a wall, and it is stored per
vertex.  A triangle left with a vertex in the middle of an edge (its neighbour was split, it
was not) is split there too, so the interpolated share has no seam along that edge.

The result depends only on the meshes: it is cached by a digest of the parts' positions,
normals, uvs and indices (:func:`scene_occlusion`: in memory and in :func:`cache_dir` on disk),
so changing the probe, its rotation, a blend or the time of day recomputes nothing — the
renderer re-averages the environment over the world cells instead (:func:`ray_radiance`) — and
a model opened again is occluded at once.
"""

from __future__ import annotations

import hashlib
import math
import os
import threading
import time
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np

from relightviewer.cores import usable_cores
from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report

__all__ = [
    "DirectionLevels",
    "MAX_RAYS",
    "LEVELS_ENV_VAR",
    "OCCLUSION_LEVELS",
    "OCCLUSION_SAMPLES",
    "OpenShares",
    "PartTransfer",
    "REFINE_LEVELS",
    "Visibility",
    "SceneOcclusion",
    "cache_dir",
    "compute_occlusion",
    "mesh_digest",
    "model_bounds",
    "occlusion_factor",
    "pack_bits",
    "ray_count",
    "ray_directions",
    "ray_radiance",
    "scene_occlusion",
    "subdivide",
    "unpack_bits",
    "direction_levels",
    "visibility",
    "visibility_bits",
    "with_shares",
]

#: World directions (rays per vertex, both sides together; a multiple of 32, at most
#: :data:`MAX_RAYS`): 256 cells of ~0.05 sr, ~13° apart.
OCCLUSION_SAMPLES = 256
#: The shader's capacity: two uvec4 vertex attributes of 32 bits each.
MAX_RAYS = 256
#: Longest triangle edge kept, as a fraction of the diagonal of the model's bounds (the ground
#: part gets three times as long edges: far from the walls its occlusion hardly varies) ...
MAX_EDGE_FRACTION = 1.0 / 15.0
#: ... and the shortest one split further where the corners' visibility differs.
MIN_EDGE_FRACTION = 1.0 / 60.0
#: A triangle is split while two of its corners' bits differ in more than this many directions.
SPLIT_BITS = 48
#: The ground's longest edge far from the other parts, as a multiple of theirs (8x: the
#: default building's ground 2642 -> 1432 triangles); within :data:`GROUND_NEAR_REACH` of
#: their bounds (a fraction of the diagonal) its triangles are split further, down to its 3x
#: (0.25 instead of 0.6 saved 500 more triangles but made the error 2.8x today's against
#: a finer re-mesh: benchmarks/reference.md).
GROUND_FAR_SCALE = 8.0
GROUND_NEAR_REACH = 0.6
#: Rays cast first per vertex (spread over the sphere): a back side all of whose probe rays hit
#: (a closed building's inside) is taken as enclosed, its other rays not cast.
PROBE_RAYS = 32
#: Levels of finer directions cast where a vertex's visibility changes between neighbouring
#: cells (an occluder's silhouette, e.g. the eave line): each level has 4x the directions of the
#: one above (256 -> 1024 -> 4096: cells ~13°, ~6.5°, ~3.2° apart), cast only for the children of
#: the cells whose bit differs from a same-side neighbour's (:func:`visibility`).  Two levels
#: are what studio_small_03's softbox under house1's eaves needs (benchmarks/reference.md) ...
REFINE_LEVELS = 2
#: ... but cost ~4x the rays (3-5x the time), so the library's default (:func:`compute_occlusion`,
#: :func:`scene_occlusion`) is none: the viewer computes levels 0 first and refines in a second
#: job; ``relightviewer render`` passes its ``--occlusion-levels`` (default :data:`REFINE_LEVELS`:
#: the refined result is cached per mesh) through ``render_frames(occlusion_levels=)``.
OCCLUSION_LEVELS = 0
#: Environment variable that sets the refinement the viewer and ``relightviewer render`` use by
#: default (``0`` or ``2``; unset: :data:`REFINE_LEVELS`): ``0`` on a slow machine, or where
#: many short sessions each pay the first precompute (the test suite sets it).
LEVELS_ENV_VAR = "RELIGHTVIEWER_OCCLUSION_LEVELS"


def default_refine_levels() -> int:
    """The viewer's and ``render``'s default refinement: :data:`LEVELS_ENV_VAR` if set, else
    :data:`REFINE_LEVELS`.  A value other than 0 or :data:`REFINE_LEVELS` is refused in one line."""
    value = os.environ.get(LEVELS_ENV_VAR, "").strip()
    if not value:
        return REFINE_LEVELS
    if value not in ("0", str(REFINE_LEVELS)):
        raise InputError(f"{LEVELS_ENV_VAR}={value!r}: use 0 (256 directions) or {REFINE_LEVELS} (refined)")
    return int(value)


#: Neighbours of a cell compared for that test (a Fibonacci cell has ~6).
NEIGHBOURS = 6
#: A vertex is refined only where, on one of its sides, the cosine-weighted cells a silhouette
#: crosses exceed this share of its open cells: where the open share is small against its
#: uncertainty (walls under an eave), not where a little is blocked out of a wide open sky.
#: 0: every vertex a silhouette crosses (studio_small_03 / house1 p90 8.2 %); 0.5 casts 11 %
#: fewer rays for 9.7 % (benchmarks/reference.md).
REFINE_RATIO = 0.0


@dataclass(frozen=True, eq=False)
class PartTransfer:
    """One part re-meshed for occlusion, with its blocked transfer per vertex.

    Attributes
    ----------
    positions, normals : (V, 3) float32
    uvs : (V, 2) float32
    indices : (T, 3) uint32
    visibility : (V, R / 32) uint32
        Bit ``r % 32`` of word ``r // 32``: the ray towards :func:`ray_directions` ``(R)[r]``
        escapes (module docstring).
    refined : (E, 2) uint32
        ``(vertex, cell)`` pairs of the finest level of :func:`direction_levels` ``(R, levels)``
        whose visibility differs from its level-0 cell's bit (:func:`visibility`).
    levels : int
        The refinement levels ``refined`` refers to (0: none).
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    visibility: np.ndarray
    refined: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.uint32))
    levels: int = 0

    @property
    def rays(self) -> int:
        """``R``, the number of world directions."""
        return 32 * int(self.visibility.shape[1])


@dataclass(frozen=True, eq=False)
class SceneOcclusion:
    """A scene's occlusion: a :class:`PartTransfer` per part name, and what it cost; ``shares``
    an :class:`OpenShares` per part name where a worker built them (:func:`with_shares`; the
    renderer builds the missing ones on its first frame)."""

    key: str
    parts: dict
    rays: int
    seconds: float
    embree: bool
    shares: dict = field(default_factory=dict)

    @property
    def levels(self) -> int:
        """The refinement levels of its parts (:data:`REFINE_LEVELS`; 0: none)."""
        return max((t.levels for t in self.parts.values()), default=0)


def with_shares(occ: SceneOcclusion, progress: ProgressFn | None = None) -> SceneOcclusion:
    """``occ`` with every part's :class:`OpenShares` built (seconds for a refined house: done in
    the worker, so the render thread only evaluates them); ``occ`` itself is left as cached."""
    import dataclasses

    shares = dict(occ.shares)
    for i, (name, t) in enumerate(occ.parts.items()):
        if name not in shares:
            shares[name] = OpenShares(t)
        report(progress, (i + 1) / len(occ.parts), "occlusion share tables")
    return dataclasses.replace(occ, shares=shares)


def mesh_digest(parts) -> str:
    """SHA-1 of every part's name, positions, normals, uvs and indices: the occlusion cache key."""
    h = hashlib.sha1()
    for p in parts:
        h.update(p.name.encode("utf-8"))
        for a in (p.positions, p.normals, p.uvs, p.indices):
            a = np.ascontiguousarray(a)
            h.update(str(a.dtype).encode() + str(a.shape).encode())
            h.update(a.tobytes())
    return h.hexdigest()


def subdivide(positions, normals, uvs, indices, max_edge: float, max_iter: int = 10):
    """Split triangles (1 → 4 at the edge midpoints) until no edge is longer than ``max_edge``.

    Attributes are interpolated linearly (normals re-normalised); vertices are shared again
    afterwards where all their attributes are equal.  Neighbours split a different number of
    times meet at T-junctions on a straight edge (no gap in the geometry).

    Returns ``(positions, normals, uvs, indices)`` as float32 / uint32 arrays.
    """
    if not (max_edge > 0 and math.isfinite(max_edge)):
        raise InputError(f"max_edge must be a positive length, got {max_edge}")
    attrs = np.concatenate([np.asarray(positions, np.float64), np.asarray(normals, np.float64),
                            np.asarray(uvs, np.float64)], axis=1)  # fmt: skip
    tri = attrs[np.asarray(indices, np.int64).reshape(-1, 3)]  # (T, 3, 8)
    done = []
    for _ in range(max_iter):
        p = tri[:, :, :3]
        edges = np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2).max(axis=1)
        long = edges > max_edge
        if not long.any():
            break
        done.append(tri[~long])
        t = tri[long]
        m01, m12, m20 = (t[:, 0] + t[:, 1]) / 2, (t[:, 1] + t[:, 2]) / 2, (t[:, 2] + t[:, 0]) / 2
        tri = np.concatenate([np.stack([t[:, 0], m01, m20], 1), np.stack([m01, t[:, 1], m12], 1),
                              np.stack([m20, m12, t[:, 2]], 1), np.stack([m01, m12, m20], 1)])  # fmt: skip
    done.append(tri)
    soup = np.concatenate(done).reshape(-1, 8).astype(np.float32)
    n = soup[:, 3:6]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    soup[:, 3:6] = np.where(length > 0, n / np.maximum(length, 1e-30), n)
    verts, inverse = np.unique(soup, axis=0, return_inverse=True)
    return (np.ascontiguousarray(verts[:, :3]), np.ascontiguousarray(verts[:, 3:6]),
            np.ascontiguousarray(verts[:, 6:8]), inverse.reshape(-1, 3).astype(np.uint32))  # fmt: skip


def ray_count(samples: int) -> int:
    """The number of world directions for ``samples``: rounded up to a multiple of 32, 32 … 256."""
    samples = int(samples)
    if samples < 1:
        raise InputError(f"occlusion samples must be >= 1, got {samples}")
    return min(MAX_RAYS, 32 * math.ceil(samples / 32))


def ray_directions(count: int = OCCLUSION_SAMPLES) -> np.ndarray:
    """(count, 3) float64 unit world directions: a Fibonacci sphere (equal-area cells), the pattern
    every vertex's visibility bits refer to and the shader's ``u_occ_dir``."""
    i = np.arange(int(count)) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _intersector(positions: np.ndarray, indices: np.ndarray):
    import trimesh

    mesh = trimesh.Trimesh(positions, indices, process=False, validate=False)
    if trimesh.ray.has_embree:
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        return RayMeshIntersector(mesh), True
    from trimesh.ray.ray_triangle import RayMeshIntersector

    return RayMeshIntersector(mesh), False


class _Caster:
    """Rays from either side of a set of points (float32 throughout): Embree's occlusion query
    (any hit, ~4x trimesh's ``intersects_any``) where installed, else trimesh's intersector.
    ``occluder``: :func:`_intersector` of the same triangles, built before (:func:`compute_occlusion`
    casts every re-mesh level's new points against one scene)."""

    def __init__(self, positions, indices, points, normals, offset: float, dirs, occluder=None) -> None:
        self.caster, self.embree = _intersector(positions, indices) if occluder is None else occluder
        wrap = getattr(self.caster, "_scene", None)
        self.scene = getattr(wrap, "scene", None) if self.embree else None
        origin, scale = (wrap.origin, wrap.scale) if self.scene is not None else (0.0, 1.0)
        # (2N,): the origins off the front (+normal) side, then the back side, in Embree's frame
        sides = np.concatenate([points + offset * normals, points - offset * normals])
        self.half = len(points)
        self.origins = _rows16(((sides - origin) * scale).astype(np.float32))
        self.dirs = [_rows16(np.asarray(d, np.float32)) for d in dirs]

    def hits(self, vi: np.ndarray, side: np.ndarray, level: int, di: np.ndarray) -> np.ndarray:
        """(len(vi),) bool: the rays towards level ``level``'s directions ``di`` from vertex
        ``vi``'s ``side`` (True: the back) hit anything."""
        return self.cast(np.where(side, vi + self.half, vi), level, di)

    def cast(self, at: np.ndarray, level: int, di: np.ndarray) -> np.ndarray:
        """:meth:`hits` from the origins ``at`` (vertex + N on the back side).  The rays go to
        Embree :data:`_RAY_BATCH` at a time, gathered into two buffers that stay in the cache."""
        dirs = self.dirs[level]
        if self.scene is None:
            o, d = np.take(self.origins, at), np.take(dirs, di)
            return self.caster.intersects_any(_xyz(o).astype(np.float64), _xyz(d).astype(np.float64))
        n = len(at)
        out = np.empty(n, bool)
        o, d = np.empty(min(n, _RAY_BATCH), np.complex128), np.empty(min(n, _RAY_BATCH), np.complex128)
        for s in range(0, n, _RAY_BATCH):
            m = min(n - s, _RAY_BATCH)
            np.take(self.origins, at[s : s + m], out=o[:m], mode="clip")  # (in range: no buffer)
            np.take(dirs, di[s : s + m], out=d[:m], mode="clip")
            np.not_equal(self.scene.run(_xyz(o[:m]), _xyz(d[:m]), query="OCCLUDED"), -1, out=out[s : s + m])
        return out


#: Rays handed to Embree at a time (:meth:`_Caster.cast`): their origins and directions, 16
#: bytes each, stay in the cache.
_RAY_BATCH = 16384


def _rows16(a: np.ndarray) -> np.ndarray:
    """(n, 3) float32 → (n,) complex128: each row padded to 16 bytes, so that gathering rows moves
    one item a row (~2.5x faster than ``np.take`` of (n, 3) rows)."""
    out = np.zeros((len(a), 4), np.float32)
    out[:, :3] = a
    return out.view(np.complex128).reshape(-1)


def _xyz(rows: np.ndarray) -> np.ndarray:
    """(n, 3) float32: a :func:`_rows16` array's rows as x, y, z (a strided view, which Embree
    reads as it is)."""
    return rows.view(np.float32).reshape(-1, 4)[:, :3]


#: Threads that work out the visibility (chunks of points: numpy's array work and Embree's
#: queries release the GIL).
_THREADS = min(4, usable_cores())


def pack_bits(open_: np.ndarray) -> np.ndarray:
    """(N, R) bool → (N, R / 32) uint32, ray ``r`` in bit ``r % 32`` of word ``r // 32``."""
    packed = np.packbits(np.asarray(open_, bool), axis=1, bitorder="little")  # (N, R / 8)
    return np.ascontiguousarray(packed).view("<u4").astype(np.uint32)


def unpack_bits(words: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pack_bits`: (N, W) uint32 → (N, 32·W) bool."""
    w = np.asarray(words, np.uint32)
    return ((w[..., None] >> np.arange(32, dtype=np.uint32)) & 1).astype(bool).reshape(len(w), -1)


@dataclass(frozen=True, eq=False)
class DirectionLevels:
    """The world directions of every refinement level (:data:`REFINE_LEVELS`).

    Attributes
    ----------
    dirs : list of (R·4^k, 3) float64
        Level ``k``'s Fibonacci sphere (:func:`ray_directions`).
    parent : list of (R·4^k,) int64
        Level ``k``'s cells' parent at level ``k − 1`` (the nearest direction; ``parent[0]`` empty).
    neighbours : list of (R·4^k, NEIGHBOURS) int64
        Each cell's nearest other cells at its level.
    root : (R·4^L,) int64
        The finest cells' ancestor at level 0.
    """

    dirs: list
    parent: list
    neighbours: list
    root: np.ndarray

    @property
    def fine(self) -> int:
        """The finest level's number of cells."""
        return len(self.root)


_LEVELS_CACHE: dict = {}


def direction_levels(count: int, levels: int = REFINE_LEVELS) -> DirectionLevels:
    """The directions of ``count`` cells refined ``levels`` times, 4 children a cell (cached)."""
    from scipy.spatial import cKDTree

    key = (int(count), int(levels))
    with _CACHE_LOCK:
        hit = _LEVELS_CACHE.get(key)
    if hit is not None:
        return hit
    dirs = [ray_directions(count * 4**k) for k in range(levels + 1)]
    trees = [cKDTree(d) for d in dirs]
    parent = [np.zeros(0, np.int64)] + [trees[k - 1].query(dirs[k])[1].astype(np.int64) for k in range(1, levels + 1)]
    k_nb = min(NEIGHBOURS + 1, len(dirs[0]))
    neighbours = [t.query(d, k_nb)[1][:, 1:].astype(np.int64) for t, d in zip(trees, dirs)]
    root = np.arange(len(dirs[-1]))
    for k in range(levels, 0, -1):
        root = parent[k][root]
    out = DirectionLevels(dirs, parent, neighbours, root)
    with _CACHE_LOCK:
        _LEVELS_CACHE[key] = out
    return out


@dataclass(frozen=True, eq=False)
class Visibility:
    """:func:`visibility`'s result: the level-0 bits, the finest level's cells that differ from
    their level-0 ancestor's bit, whether Embree cast the rays and how many were cast."""

    bits: np.ndarray  # (N, R / 32) uint32
    refined: np.ndarray  # (E, 2) uint32: (point, finest cell), sorted
    levels: int
    embree: bool
    rays: int


def visibility(points, normals, occluder_positions, occluder_indices, *, samples: int = OCCLUSION_SAMPLES,
               offset: float, levels: int = 0, progress: ProgressFn | None = None,
               occluder=None) -> Visibility:  # fmt: skip
    """The visibility bits (module docstring) at ``points`` with unit ``normals``, refined near
    the silhouettes of what blocks them.

    Level 0 casts every cell's ray (a closed side's rays past the probe rays excepted).  Then,
    level by level (:func:`direction_levels`), a cell whose bit differs from one of its
    :data:`NEIGHBOURS` nearest cells on the same side of the surface has its ~4 children cast;
    the other children take their parent's bit.  What is kept of the finest level is where it
    differs from the level-0 bit (``refined``): the fine visibility of a point is
    ``V_j = V_root(j)`` flipped at those cells.  A finest cell on the other side of the surface
    than its level-0 cell weighs nothing (:func:`occlusion_factor`), so its ray is not cast.

    How it is fast (the same bits and pairs as the rule above done point by point:
    tests/lighting/test_lighting_occlusion_reference.py): the points are taken in Morton order
    (nearby points' rays share Embree's paths), in chunks of :data:`_CHUNK_POINTS` worked out in
    :data:`_THREADS` threads (numpy and Embree release the GIL); a chunk's bits are cell-major
    ``(cells, points)`` bool arrays, so a neighbour test is a row gather (done on the bits packed
    eight points a byte) and the rays come out grouped by direction; the rays of a level are the
    children of the level above's silhouette cells (:func:`_children`), and the finest level is
    worked out only for the children of the cells that are cast or differ from their level-0
    cell (the others inherit its bit); a cell's side is its level-0 cell's unless the tangent
    plane cuts that cell (:func:`cell_radius`), and is worked out only there.

    Parameters
    ----------
    points, normals : (N, 3) float
        World positions and unit normals.
    occluder_positions, occluder_indices : (M, 3) float, (T, 3) int
        Every triangle that can block a ray (all parts together).
    samples : int
        World directions at level 0, rounded by :func:`ray_count`.
    offset : float
        Ray origins start this far off the surface (world units), past its own triangle.
    levels : int
        Refinement levels (0: the level-0 bits only).
    occluder : optional
        :func:`_intersector` ``(occluder_positions, occluder_indices)`` built before, reused
        (:func:`compute_occlusion` casts every re-mesh level against one scene).
    """
    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    count = ray_count(samples)
    levels = int(levels)
    tree = direction_levels(count, levels)
    n = len(points)
    if n == 0:
        return Visibility(pack_bits(np.zeros((0, count), bool)), np.zeros((0, 2), np.uint32), levels, False, 0)
    # the points in Morton order: a direction's rays from nearby points follow the same paths
    # through Embree's tree (~25 % faster than in vertex order); the results are put back
    perm = _morton_order(points)
    points, normals = points[perm], normals[perm]
    caster = _Caster(np.asarray(occluder_positions, np.float64), np.asarray(occluder_indices, np.int64), points,
                     normals, offset, tree.dirs, occluder)  # fmt: skip
    probe = np.zeros(count, bool)
    probe[:: max(1, count // PROBE_RAYS)] = True
    tables = _tables(tree) if levels else None

    def chunk(start: int) -> tuple[np.ndarray, np.ndarray, int]:
        stop = min(n, start + size)
        vi = np.arange(start, stop)
        cos0 = normals[start:stop] @ tree.dirs[0].T  # (c, R)
        open0, back0, rays = _level0(caster, probe, vi, cos0)
        pairs = np.zeros((0, 2), np.int64)
        if levels:
            pairs, cast = _refine(caster, tree, tables, open0, back0, cos0, normals[start:stop], vi)
            rays += cast
        return pack_bits(open0.T), pairs, rays

    # chunks of points in _THREADS threads: numpy's array work and Embree's queries release
    # the GIL, so both cores work (the results are the same in any order); trimesh's own
    # intersector (no Embree) builds caches on first use: one thread
    threads = max(1, min(_THREADS, math.ceil(n / _MIN_CHUNK_POINTS))) if caster.embree else 1
    size = min(_CHUNK_POINTS, math.ceil(n / threads))
    starts = range(0, n, size)
    words, refined, rays = [], [np.zeros((0, 2), np.int64)], 0
    # BLAS on one thread (the chunks' cosines are small products, the same numbers on any
    # thread count): its pool's threads would spin beside ours (~15 % of the CPU time)
    from relightviewer.cores import single_threaded_blas

    with single_threaded_blas(), ThreadPoolExecutor(threads) if threads > 1 else nullcontext() as pool:
        for i, (w, pairs, cast) in enumerate(pool.map(chunk, starts) if pool else map(chunk, starts)):
            words.append(w)
            refined.append(pairs)
            rays += cast
            report(progress, min(n, (i + 1) * size) / n, "casting occlusion rays")
    bits = np.empty((n, count // 32), np.uint32)
    bits[perm] = np.concatenate(words)
    refined = np.concatenate(refined)
    point = perm[refined[:, 0]]  # each point's cells stay in order: a stable sort by point
    order = np.argsort(point.astype(_index_dtype(n)), kind="stable")
    out = np.empty(refined.shape, np.uint32)
    out[:, 0], out[:, 1] = point[order], refined[order, 1]
    return Visibility(bits, out, levels, caster.embree, rays)


def _index_dtype(n: int):
    """The narrowest signed integer type for indices below ``n`` (numpy's stable sort of 8 and
    16-bit integers is a radix sort)."""
    return np.int16 if n <= 2**15 else np.int32 if n <= 2**31 else np.int64


def _morton_order(points: np.ndarray) -> np.ndarray:
    """(N,) int64: the points in the order of their Morton (Z-order) codes, 10 bits an axis of
    their bounds."""
    lo, span = points.min(axis=0), np.ptp(points, axis=0).max() if len(points) else 0.0
    q = ((points - lo) * (1023.0 / span if span > 0 else 0.0)).astype(np.int64)
    code = np.zeros(len(points), np.int64)
    for axis in range(3):
        x = q[:, axis] & 0x3FF
        x = (x | (x << 16)) & 0x30000FF
        x = (x | (x << 8)) & 0x300F00F
        x = (x | (x << 4)) & 0x30C30C3
        x = (x | (x << 2)) & 0x9249249
        code |= x << axis
    return np.argsort(code, kind="stable")


#: Points whose rays are worked out together (cell-major (cells, points) bool arrays: at the
#: second finest of two levels ~1 MB each; 2048 left one thread idle longer at the end of a
#: call: house1's two-thread span 1.33 s against 1.19 s) ...
_CHUNK_POINTS = 1024
#: ... and the fewest given a thread of their own.
_MIN_CHUNK_POINTS = 256


def _nonzero(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rows, columns, flat indices)`` of a 2-D bool array's True entries, in C order (the
    flat indices and a division: ~2x faster than ``np.nonzero`` on a 2-D array)."""
    flat = np.flatnonzero(mask)
    rows = flat // mask.shape[1]  # (numpy's divmod of integers is ~1.5x slower)
    return rows, flat - rows * mask.shape[1], flat


def _level0(caster, probe: np.ndarray, vi: np.ndarray, cos0: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The level-0 bits of the points ``vi`` (``cos0`` (c, R): their normals' cosines with the
    level-0 directions): ``(open, back, rays cast)``, both (R, c) bool, cell-major."""
    back = np.ascontiguousarray((cos0 < 0.0).T)  # (R, c): the side each ray leaves from
    origin = (vi + caster.half * back).reshape(-1)  # each ray's origin row (_Caster.cast)
    # a few well-spread rays first: a back side whose probe rays all hit sees only the model
    # (a closed building's inside): its other rays stay blocked without being cast.  Not a
    # front side: a porch wall's probe rays may all hit while it sees the sky past a post.
    hit = np.zeros(back.shape, bool)
    cells = np.nonzero(probe)[0]
    di, _, at = _nonzero(np.broadcast_to(probe[:, None], back.shape))
    hit.reshape(-1)[at] = caster.cast(origin[at], 0, di)
    rays = len(di)
    hp, bp = hit[cells], back[cells]
    closed_back = np.all(hp | ~bp, axis=0) & bp.any(axis=0)
    closed = back & closed_back[None, :]
    di, _, at = _nonzero(~probe[:, None] & ~closed)
    hit.reshape(-1)[at] = caster.cast(origin[at], 0, di)
    rays += len(di)
    return ~(hit | closed), back, rays


@dataclass(frozen=True, eq=False)
class _Tables:
    """Index tables of a :class:`DirectionLevels` for :func:`_refine` (:func:`_tables`).

    ``root[k]``: (R_k,) each level-``k`` cell's level-0 ancestor; ``kids[k]`` / ``under[k]``
    (k ≥ 1): the level-``k`` cells of each level-``k − 1`` / level-0 cell, as
    :func:`_child_slots`; ``sin_r[k]``: (R,) ``sin`` of :func:`cell_radius` at level ``k``."""

    root: list
    kids: list
    under: list
    sin_r: list


_TABLES_CACHE: dict = {}


def _tables(tree: DirectionLevels) -> _Tables:
    """:class:`_Tables` of ``tree`` (cached with it)."""
    key = (len(tree.dirs[0]), len(tree.dirs) - 1)
    with _CACHE_LOCK:
        hit = _TABLES_CACHE.get(key)
    if hit is not None and hit[0] is tree:
        return hit[1]
    count = len(tree.dirs[0])
    root = [_level_root(tree, k) for k in range(len(tree.dirs))]
    kids = [None] + [_child_slots(tree.parent[k], len(tree.dirs[k - 1])) for k in range(1, len(tree.dirs))]
    under = [None] + [_child_slots(root[k], count) for k in range(1, len(tree.dirs))]
    sin_r = [np.sin(cell_radius(tree, k)) for k in range(len(tree.dirs))]
    out = _Tables(root, kids, under, sin_r)
    with _CACHE_LOCK:
        _TABLES_CACHE[key] = (tree, out)
    return out


def _child_slots(parent: np.ndarray, cells: int) -> tuple[list, np.ndarray]:
    """``(slots, count)`` of a child → parent map (``parent`` (n,) < ``cells``): ``count`` (cells,)
    each parent's children, ``slots[s]`` (cells,) its ``s``-th child in index order (-1 past
    the last)."""
    order = np.argsort(parent, kind="stable")
    count = np.bincount(parent, minlength=cells)
    starts = np.concatenate([[0], np.cumsum(count)[:-1]])
    slots = [np.where(count > s, order[np.minimum(starts + s, len(order) - 1)], -1).astype(np.int32)
             for s in range(int(count.max()))]  # fmt: skip
    return slots, count


def _children(table: tuple[list, np.ndarray], cells: np.ndarray, *values: np.ndarray):
    """Yield, slot by slot, ``(child, *values)``: the ``s``-th child (a :func:`_child_slots`
    table) of each of the cells ``cells`` that has one, with the ``values`` (arrays like
    ``cells``) of its entry, in the order of ``cells`` (a slot's rays share their parent's
    direction's neighbourhood, and its arrays stay small)."""
    slots, count = table
    own, n = (cells, *values), None
    for s, kid in enumerate(slots):
        if s >= count.min():  # not every cell has this child: the entries of those that do
            n = np.take(count, own[0]) if n is None else n
            keep = n > s
            own, n = tuple(np.compress(keep, a) for a in own), np.compress(keep, n)
        yield (np.take(kid, own[0]), *own[1:])


def _boundary(vis: np.ndarray, back: np.ndarray, nb: np.ndarray) -> np.ndarray:
    """(R_k, c) bool: the cells whose bit differs from a neighbour's on the same side (``vis``,
    ``back`` (R_k, c), cell-major, so a neighbour's row is one gather).  The neighbour test is
    done on the bits packed eight points a byte (bitwise: the same bools, ~8x less to move)."""
    c = vis.shape[1]
    v, b = np.packbits(vis, axis=1, bitorder="little"), np.packbits(back, axis=1, bitorder="little")
    out = np.zeros(v.shape, np.uint8)
    for s in range(nb.shape[1]):
        col = nb[:, s]
        out |= (v[col] ^ v) & ~(b[col] ^ b)
    return np.unpackbits(out, axis=1, count=c, bitorder="little").view(bool)


def _below(normals: np.ndarray, dirs: np.ndarray, pi: np.ndarray, dj: np.ndarray) -> np.ndarray:
    """``np.einsum("ij,ij->i", normals[pi], dirs[dj]) < 0`` (float64), the same bools: the dot
    products summed a column at a time, the einsum redone only where they are within 1e-12 of
    0 (where the two sums' rounding could differ in sign)."""
    dot = np.take(normals[:, 0], pi) * np.take(dirs[:, 0], dj)
    dot += np.take(normals[:, 1], pi) * np.take(dirs[:, 1], dj)
    dot += np.take(normals[:, 2], pi) * np.take(dirs[:, 2], dj)
    out = dot < 0.0
    close = np.flatnonzero(np.abs(dot) < 1e-12)
    if len(close):
        out[close] = np.einsum("ij,ij->i", normals[pi[close]], dirs[dj[close]]) < 0.0
    return out


def _cut(tables: _Tables, level: int, cos0: np.ndarray) -> np.ndarray:
    """(R, c) bool: the level-0 cells the tangent plane may cut (``cos0`` (c, R): the normals'
    cosines with the level-0 directions), so that their cells at ``level`` may lie on the other
    side than they do."""
    return np.ascontiguousarray((np.abs(cos0) < tables.sin_r[level]).T)


def _side(tree: DirectionLevels, tables: _Tables, level: int, back0: np.ndarray, cos0: np.ndarray,
          normals) -> np.ndarray:  # fmt: skip
    """(R_level, c) bool: ``normals @ tree.dirs[level].T < 0`` cell-major: the level-0 cell's
    side (``back0``) where the tangent plane does not cut it, worked out only where it does."""
    c = back0.shape[1]
    back = back0[tables.root[level]]
    cell, point, _ = _nonzero(_cut(tables, level, cos0))
    for j, p in _children(tables.under[level], cell, point):
        back.reshape(-1)[j * c + p] = _below(normals, tree.dirs[level], p, j)
    return back


def _refine(caster, tree: DirectionLevels, tables: _Tables, open0, back0, cos0, normals,
            vi) -> tuple[np.ndarray, int]:  # fmt: skip
    """:func:`visibility`'s refinement of one chunk of points ``vi`` (``open0``, ``back0`` (R, c)
    their level-0 bits and the side each level-0 ray left from, ``cos0`` (c, R) their normals'
    cosines with the level-0 directions): ``((E, 2) (point, finest cell) pairs that differ from
    the level-0 bit, sorted; rays cast)``.  Only the points a silhouette crosses (and that pass
    :data:`REFINE_RATIO`) are looked at past level 0."""
    boundary = _boundary(open0, back0, tree.neighbours[0])  # (R, c): a silhouette crosses the cell
    # refined only where the cells a silhouette crosses weigh much against the open ones
    # (cosine-weighted, per side): a wall under an eave, not an open roof
    if REFINE_RATIO == 0.0:  # the ratio below is > 0 where a silhouette cell weighs anything
        rows = np.flatnonzero((boundary & (cos0 != 0.0).T).any(axis=0))
    else:
        w = np.abs(cos0).T
        ratios = []
        for side in (~back0, back0):
            open_w = (w * (open0 & side)).sum(axis=0)
            ratios.append((w * (boundary & side)).sum(axis=0) / np.maximum(open_w, 1e-9 * w.sum(axis=0)))
        rows = np.nonzero(np.maximum(*ratios) > REFINE_RATIO)[0]
    if not len(rows):
        return np.zeros((0, 2), np.int64), 0
    if len(rows) < len(vi):
        open0, back0, boundary = open0[:, rows], back0[:, rows], boundary[:, rows]
        cos0, normals, vi = cos0[rows], normals[rows], vi[rows]
    c = len(rows)
    vis, rays, last = open0, 0, len(tree.dirs) - 1
    for k in range(1, last):  # dense: the next level's silhouette test needs every cell's bit
        back = _side(tree, tables, k, back0, cos0, normals)
        vis = vis[tree.parent[k]]
        cell, point, _ = _nonzero(boundary)  # the children of the silhouette cells are cast
        for j, p in _children(tables.kids[k], cell, point):
            at = j * c + p
            vis.reshape(-1)[at] = ~caster.hits(vi[p], back.reshape(-1)[at], k, j)
            rays += len(j)
        boundary = _boundary(vis, back, tree.neighbours[k])
    # the finest level, sparse: the children of a silhouette cell are cast, the others inherit
    # their parent's bit, so only those of the silhouette cells and of the cells whose bit
    # differs from their level-0 cell's can differ from it; a child cast from the other side
    # than its level-0 cell weighs nothing (occlusion_factor), so it is neither kept nor cast.
    # A child's side is its level-0 cell's unless the tangent plane cuts that cell (``cut``):
    # worked out only there.
    up, fine, kids = tables.root[last - 1], len(tree.dirs[last]), tables.kids[last]
    cell, point, at = _nonzero(boundary | (vis != open0[up]))
    cast = boundary.reshape(-1)[at]
    at = up[cell] * c + point  # their level-0 cell's (R, c) entries
    open_, back, cut = open0.reshape(-1)[at], back0.reshape(-1)[at], _cut(tables, last, cos0).reshape(-1)[at]
    # a pair's point and bits in one integer, its children's rays and keys worked out from it
    code = point * 8 + cast * 4 + back * 2 + open_
    kt = np.int32 if c * fine < 2**31 else np.int64
    keys = []  # point-major keys (point · fine + cell) of the cells kept
    # not cut, cast: every child is cast; kept where it differs from the level-0 bit
    w = cast & ~cut
    for j, code_ in _children(kids, cell[w], code[w]):
        p = code_ >> 3
        hit = caster.cast(vi[p] + caster.half * ((code_ >> 1) & 1), last, j)
        kept = hit == (code_ & 1).astype(bool)  # open (not hit) != open0
        keys.append(p[kept].astype(kt) * kt(fine) + j[kept])
        rays += len(j)
    # not cut, not cast: every child inherits a bit that differs from the level-0 one
    w = ~cast & ~cut
    for j, key0 in _children(kids, cell[w], point[w].astype(kt) * kt(fine)):
        keys.append(key0 + j)
    # cut: a child on the other side than its level-0 cell is neither cast nor kept
    for j, code_ in _children(kids, cell[cut], code[cut]):
        p = code_ >> 3
        side_ok = _below(normals, tree.dirs[last], p, j) == ((code_ >> 1) & 1).astype(bool)
        differs = (code_ & 4) == 0  # not cast: inherited from a parent that differs
        w = np.flatnonzero((code_ & 4).astype(bool) & side_ok)
        hit = caster.cast(vi[p[w]] + caster.half * ((code_[w] >> 1) & 1), last, j[w])
        differs[w] = hit == (code_[w] & 1).astype(bool)
        rays += len(w)
        kept = differs & side_ok
        keys.append(p[kept].astype(kt) * kt(fine) + j[kept])
    key = np.sort(np.concatenate(keys))  # by point, then cell
    point = key // kt(fine)
    return np.stack([vi[point], key - point * kt(fine)], axis=1).astype(np.int64), rays


def visibility_bits(points, normals, occluder_positions, occluder_indices, *, samples: int = OCCLUSION_SAMPLES,
                    offset: float, progress: ProgressFn | None = None) -> tuple[np.ndarray, bool, int]:  # fmt: skip
    """The level-0 visibility bits alone (:func:`visibility` with ``levels=0``): ``(N, R / 32)
    uint32``, whether Embree cast the rays, and how many rays were cast."""
    v = visibility(points, normals, occluder_positions, occluder_indices, samples=samples, offset=offset, levels=0,
                   progress=progress)  # fmt: skip
    return v.bits, v.embree, v.rays


def model_bounds(parts) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` (3,) of the model the edge lengths are fractions of: every part but the
    ground (all of them where there is nothing else), parts without vertices left out."""
    with_points = [p for p in parts if len(p.positions)]
    solid = [p for p in with_points if p.name != "ground"] or with_points
    if not solid:
        return np.zeros(3), np.zeros(3)
    lo = np.min([np.asarray(p.positions).min(axis=0) for p in solid], axis=0)
    hi = np.max([np.asarray(p.positions).max(axis=0) for p in solid], axis=0)
    return lo, hi


def compute_occlusion(parts, *, samples: int = OCCLUSION_SAMPLES, max_edge: float | None = None,
                      min_edge: float | None = None, levels: int | None = None,
                      progress: ProgressFn | None = None) -> SceneOcclusion:  # fmt: skip
    """Re-mesh every part and compute its visibility against all parts, finer where it varies.

    Every part is first split (:func:`subdivide`) until no edge is longer than ``max_edge``
    (default :data:`MAX_EDGE_FRACTION` of the diagonal of the non-ground parts' bounds); then,
    level by level, a triangle is split 1 → 4 at its edge midpoints (one vertex per edge, shared
    by the triangles on both sides, and by a neighbour split later) while its corners' bits differ
    in more than :data:`SPLIT_BITS` directions and its longest edge is longer than ``min_edge``
    (default :data:`MIN_EDGE_FRACTION` of the diagonal): the eave's shadow line on a wall gets short
    edges, an open roof keeps long ones.  A part named ``ground`` gets three times both lengths
    within :data:`GROUND_NEAR_REACH` of the other parts' bounds, :data:`GROUND_FAR_SCALE` times
    the longest one beyond.
    Last, a triangle with a vertex in the middle of one of its edges (a T-junction: its neighbour
    was split, it was not) is split in two there, until none is left (:func:`_close_t_junctions`):
    the open share is interpolated across every edge from the same vertices on both sides, so
    it has no seam.  The directions are refined ``levels`` times near silhouettes
    (:func:`visibility`; default :data:`OCCLUSION_LEVELS`).
    """
    from relightviewer.progress import sub_range

    start = time.perf_counter()
    parts = list(parts)
    levels = OCCLUSION_LEVELS if levels is None else int(levels)
    if not parts:
        raise InputError("no parts to compute occlusion for")
    if not 0 <= levels <= 3:
        raise InputError(f"occlusion refinement levels must be 0 ... 3, got {levels}")
    lo, hi = model_bounds(parts)
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    edge = diag * MAX_EDGE_FRACTION if max_edge is None else float(max_edge)
    fine = min(edge, diag * MIN_EDGE_FRACTION if min_edge is None else float(min_edge))
    occ_pos = np.concatenate([np.asarray(p.positions, np.float64) for p in parts])
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    occ_idx = np.concatenate([np.asarray(p.indices, np.int64).reshape(-1, 3) + o for p, o in zip(parts, offsets)])
    scale = [3.0 if p.name == "ground" else 1.0 for p in parts]
    far = [max(GROUND_FAR_SCALE, k) if p.name == "ground" else k for p, k in zip(parts, scale)]
    meshes = [subdivide(p.positions, p.normals, p.uvs, p.indices, edge * k) for p, k in zip(parts, far)]
    report(progress, 0.05, "splitting long triangles")
    # one vertex table for the scene: attributes (position, normal, uv), ray origin, bits
    attrs = np.concatenate([np.concatenate([m[0], m[1], m[2]], axis=1) for m in meshes]).astype(np.float32)
    points = np.concatenate([_inside(m[0], m[3]) for m in meshes])
    base = np.cumsum([0] + [len(m[0]) for m in meshes[:-1]])
    tris = np.concatenate([m[3].astype(np.int64) + o for m, o in zip(meshes, base)])
    tri_part = np.concatenate([np.full(len(m[3]), i) for i, m in enumerate(meshes)])
    min_len = np.asarray(scale)[tri_part] * fine
    near_len = np.asarray(scale)[tri_part] * edge
    reach = GROUND_NEAR_REACH * diag
    for _ in range(10):  # the ground near the other parts: down to its near length
        corner = attrs[:, :3][tris].astype(np.float64)
        c = corner.mean(axis=1)
        near = np.all((c > lo - reach) & (c < hi + reach), axis=1)
        longest = np.linalg.norm(corner - np.roll(corner, -1, axis=1), axis=2).max(axis=1)
        pre = near & (longest > near_len * (1 + 1e-6))
        if not pre.any():
            break
        attrs, points, tris, tri_part, min_len = _split(attrs, points, tris, tri_part, min_len, pre, 1e-6 * diag)
        near_len = np.asarray(scale)[tri_part] * edge
    words = ray_count(samples) // 32
    bits = np.zeros((0, words), np.uint32)
    refined = [np.zeros((0, 2), np.int64)]
    embree, rays, level = False, 0, 0
    tol = 1e-6 * diag
    occluder = _intersector(occ_pos, occ_idx)  # one scene for every level's new points
    while True:
        new = slice(len(bits), len(attrs))
        normals = attrs[new, 3:6].astype(np.float64)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 0, normals / np.maximum(length, 1e-30), [[0.0, 1.0, 0.0]])
        v = visibility(points[new], normals, occ_pos, occ_idx, samples=samples, offset=1e-4 * diag, levels=levels,
                       progress=sub_range(progress, 0.05 + 0.9 * (1 - 0.5 ** level),
                                          0.05 + 0.9 * (1 - 0.5 ** (level + 1))), occluder=occluder)  # fmt: skip
        refined.append(v.refined.astype(np.int64) + [len(bits), 0])
        bits, embree, rays, level = np.concatenate([bits, v.bits]), v.embree, rays + v.rays, level + 1
        split = _to_split(attrs, bits, tris, min_len)
        if not split.any():
            break
        attrs, points, tris, tri_part, min_len = _split(attrs, points, tris, tri_part, min_len, split, tol)
    tris, tri_part = _close_t_junctions(attrs, tris, tri_part, tol)
    refined = np.concatenate(refined)
    out = {}
    for i, p in enumerate(parts):
        t = tris[tri_part == i]
        used, inverse = np.unique(t.reshape(-1), return_inverse=True)
        a = attrs[used]
        renumber = np.full(len(attrs), -1, np.int64)
        renumber[used] = np.arange(len(used))
        new = renumber[refined[:, 0]]
        r = np.stack([new[new >= 0], refined[new >= 0, 1]], axis=1)
        key = r[:, 0] * (1 << 32) + r[:, 1]
        if len(key) > 1 and (key[1:] <= key[:-1]).any():  # sorted already: renumber keeps the order
            r = r[np.argsort(key, kind="stable")]
        r = r.astype(np.uint32)
        out[p.name] = PartTransfer(np.ascontiguousarray(a[:, :3]), np.ascontiguousarray(a[:, 3:6]),
                                   np.ascontiguousarray(a[:, 6:8]), inverse.reshape(-1, 3).astype(np.uint32),
                                   bits[used], np.ascontiguousarray(r), int(levels))  # fmt: skip
    return SceneOcclusion(mesh_digest(parts), out, rays, time.perf_counter() - start, embree)


def _to_split(attrs, bits, tris, min_len) -> np.ndarray:
    """(T,) bool: triangles whose corners' bits differ in more than SPLIT_BITS directions along
    some edge, and whose longest edge is longer than their ``min_len``."""
    p = attrs[:, :3][tris]  # (T, 3, 3)
    longest = np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2).max(axis=1)
    cand = np.nonzero(longest > min_len)[0]
    if not len(cand):
        return np.zeros(len(tris), bool)
    t = tris[cand]
    diff = np.zeros(len(cand), np.int64)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        x = np.bitwise_xor(bits[t[:, i]], bits[t[:, j]])
        diff = np.maximum(diff, np.unpackbits(x.view(np.uint8), axis=1).sum(axis=1))
    out = np.zeros(len(tris), bool)
    out[cand[diff > SPLIT_BITS]] = True
    return out


def _midpoint_attrs(attrs, edges) -> np.ndarray:
    """(E, 8) float64: the attributes halfway along ``edges`` (E, 2), the normal re-normalised."""
    mid = (attrs[edges[:, 0]].astype(np.float64) + attrs[edges[:, 1]]) / 2.0
    n = mid[:, 3:6]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    mid[:, 3:6] = np.where(length > 0, n / np.maximum(length, 1e-30), n)
    return mid


class _Midpoints:
    """Finds the vertex of a part with the attributes of an edge's midpoint (within ``tol`` in
    position, 1e-4 in normal and uv): one k-d tree over the vertex positions."""

    def __init__(self, attrs, vertex_part, tol: float) -> None:
        from scipy.spatial import cKDTree

        self.attrs, self.vertex_part, self.tol = attrs, vertex_part, tol
        self.tree = cKDTree(attrs[:, :3].astype(np.float64)) if len(attrs) else None

    def find(self, edges, edge_part) -> np.ndarray:
        """(E,) int64: the midpoint vertex of each edge (E, 2), else -1."""
        out = np.full(len(edges), -1, np.int64)
        if not len(edges) or self.tree is None:
            return out
        mid = _midpoint_attrs(self.attrs, edges)
        k = min(4, len(self.attrs))  # vertices at one place: a crease's sides, another part's corner
        dist, cand = self.tree.query(mid[:, :3], k=k, distance_upper_bound=self.tol)
        dist, cand = dist.reshape(len(edges), k), cand.reshape(len(edges), k)
        near = np.isfinite(dist)
        e, slot = np.nonzero(near)
        v = cand[e, slot]
        same = self.vertex_part[v] == edge_part[e]
        same &= np.abs(self.attrs[v, 3:].astype(np.float64) - mid[e, 3:]).max(axis=1) < 1e-4
        e, v = e[same][::-1], v[same][::-1]
        out[e] = v  # the nearest such vertex (written last)
        return out


def _unique_edges(edges, n_vertices: int):
    """``(unique (U, 2) sorted pairs, first index, inverse)`` of undirected ``edges`` (E, 2)."""
    e = np.sort(edges, axis=1).astype(np.int64)
    keys, first, inverse = np.unique(e[:, 0] * n_vertices + e[:, 1], return_index=True, return_inverse=True)
    return np.stack([keys // n_vertices, keys % n_vertices], axis=1), first, inverse.reshape(-1)


def _vertex_part(n_vertices: int, tris, tri_part) -> np.ndarray:
    vp = np.full(n_vertices, -1, np.int64)
    vp[tris.reshape(-1)] = np.repeat(tri_part, 3)
    return vp


def _split(attrs, points, tris, tri_part, min_len, split, tol: float):
    """Split the ``split`` triangles 1 → 4 at their edge midpoints, one vertex per edge: a
    midpoint that already exists (the neighbour across the edge was split before) is reused."""
    t = tris[split]
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])  # (3S, 2): e01, e12, e20
    uniq, first, inverse = _unique_edges(edges, len(attrs))
    s = len(t)
    part_of_edge = np.tile(tri_part[split], 3)[first]
    have = _Midpoints(attrs, _vertex_part(len(attrs), tris, tri_part), tol).find(uniq, part_of_edge)
    make = have < 0
    mid = _midpoint_attrs(attrs, uniq[make])
    # the ray origin: a twentieth of the way into the triangle it was first made for
    owner = t[first[make] % s]
    centroid = attrs[owner][:, :, :3].astype(np.float64).mean(axis=1)
    origin = mid[:, :3] + 0.05 * (centroid - mid[:, :3])
    ids_of_edge = have.copy()
    ids_of_edge[make] = len(attrs) + np.arange(int(make.sum()))
    ids = ids_of_edge[inverse]
    m01, m12, m20 = ids[:s], ids[s : 2 * s], ids[2 * s :]
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    children = np.concatenate([np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                               np.stack([m20, m12, c], 1), np.stack([m01, m12, m20], 1)])  # fmt: skip
    keep = ~split
    return (np.concatenate([attrs, mid.astype(np.float32)]), np.concatenate([points, origin]),
            np.concatenate([tris[keep], children]), np.concatenate([tri_part[keep], np.tile(tri_part[split], 4)]),
            np.concatenate([min_len[keep], np.tile(min_len[split], 4)]))  # fmt: skip


def _close_t_junctions(attrs, tris, tri_part, tol: float, max_iter: int = 32):
    """``(tris, tri_part)`` without T-junctions: a triangle one of whose edges has a vertex of its
    part at its midpoint (a neighbour split where it was not: :func:`subdivide` splits triangles
    by their own edge lengths, the adaptive levels by their own bits) is split in two there,
    the first such edge first, until no edge has one.  Every vertex's attributes exist already,
    so no ray is cast; only the halves of split edges are looked at again (the new edge from
    the opposite corner runs inside the old triangle, where no vertex lies)."""
    finder = _Midpoints(attrs, _vertex_part(len(attrs), tris, tri_part), tol)
    n = len(attrs)
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    uniq, first, inverse = _unique_edges(edges, n)
    have = finder.find(uniq, np.tile(tri_part, 3)[first])
    known_keys, known_mid = uniq[:, 0] * n + uniq[:, 1], have  # sorted keys
    # the triangles to look at: all first, then only the halves just made (an edge's midpoint, once
    # found or not, never changes, so a triangle that had none keeps having none)
    cand = np.arange(len(tris))
    for _ in range(max_iter):
        tc = tris[cand]
        e = np.sort(np.concatenate([tc[:, [0, 1]], tc[:, [1, 2]], tc[:, [2, 0]]]), axis=1).astype(np.int64)
        keys = e[:, 0] * n + e[:, 1]
        pos = np.minimum(np.searchsorted(known_keys, keys), len(known_keys) - 1)
        mid = np.where(known_keys[pos] == keys, known_mid[pos], -1).reshape(3, -1).T  # (C, 3)
        hanging = mid >= 0
        sel = np.nonzero(hanging.any(axis=1))[0]
        if not len(sel):
            break
        rows = cand[sel]
        k = np.argmax(hanging[sel], axis=1)
        t = tris[rows]
        ar = np.arange(len(rows))
        a, b, o, m = t[ar, k], t[ar, (k + 1) % 3], t[ar, (k + 2) % 3], mid[sel, k]
        keep = np.ones(len(tris), bool)
        keep[rows] = False
        tris = np.concatenate([tris[keep], np.stack([a, m, o], 1), np.stack([m, b, o], 1)])
        cand = np.arange(len(tris) - 2 * len(rows), len(tris))
        tri_part = np.concatenate([tri_part[keep], tri_part[rows], tri_part[rows]])
        halves, hfirst, _ = _unique_edges(np.concatenate([np.stack([a, m], 1), np.stack([m, b], 1)]), n)
        hkeys = halves[:, 0] * n + halves[:, 1]
        fresh = ~_isin_sorted(hkeys, known_keys)
        found = finder.find(halves[fresh], np.tile(tri_part[rows], 2)[hfirst][fresh])
        order = np.argsort(np.concatenate([known_keys, hkeys[fresh]]))
        known_keys = np.concatenate([known_keys, hkeys[fresh]])[order]
        known_mid = np.concatenate([known_mid, found])[order]
    return tris, tri_part


def _inside(positions: np.ndarray, indices: np.ndarray, share: float = 0.05) -> np.ndarray:
    """Vertices moved ``share`` of the way towards the mean centroid of their triangles: a vertex
    on another surface (a wall's foot on the ground) is then on its own side of it, so its rays
    neither start inside that surface nor miss it (the value is the one just inside the part)."""
    pos = np.asarray(positions, np.float64)
    tri = np.asarray(indices, np.int64).reshape(-1, 3)
    if tri.size == 0:
        return pos
    centroid = pos[tri].mean(axis=1)
    acc = np.zeros_like(pos)
    count = np.zeros(len(pos))
    for k in range(3):
        np.add.at(acc, tri[:, k], centroid)
        np.add.at(count, tri[:, k], 1.0)
    used = count > 0
    out = pos.copy()
    out[used] += share * (acc[used] / count[used, None] - pos[used])
    return out


_CACHE: OrderedDict[tuple, SceneOcclusion] = OrderedDict()
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 4


#: Environment variable naming the on-disk occlusion cache folder ("off": no disk cache).
CACHE_ENV = "RELIGHTVIEWER_CACHE_DIR"
#: Version of the on-disk format and of the computation (bump when either changes).
_DISK_VERSION = 5


def cache_dir():
    """Where computed occlusions are kept between runs: ``$RELIGHTVIEWER_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/relightviewer`` (``~/.cache/relightviewer``), sub-folder ``occlusion``;
    ``None`` when the variable says ``off``."""
    import os
    from pathlib import Path

    root = os.environ.get(CACHE_ENV, "").strip()
    if root.lower() == "off":
        return None
    if not root:
        root = str(Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "relightviewer")
    return Path(root) / "occlusion"


def _disk_path(key: tuple):
    """The cache file of a mesh digest and sample count, for this format and this code: the name
    carries :func:`relightviewer.lighting.memo.code_fingerprint`, so an edited or upgraded
    package computes the occlusion again rather than reading another version's."""
    from relightviewer.lighting.memo import code_fingerprint

    folder = cache_dir()
    if folder is None:
        return None
    levels = f"-L{key[2]}" if len(key) > 2 and key[2] else ""
    return folder / f"v{_DISK_VERSION}-{code_fingerprint()[:12]}-{key[0]}-{key[1]}{levels}.npz"


def _load_disk(key: tuple, parts) -> SceneOcclusion | None:
    path = _disk_path(key)
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            names = [str(n) for n in z["names"]]
            if names != [p.name for p in parts]:
                return None
            levels = int(z["levels"])
            if levels != (key[2] if len(key) > 2 else 0):
                return None
            out = {n: PartTransfer(z[f"{i}_p"], z[f"{i}_n"], z[f"{i}_uv"], z[f"{i}_i"], z[f"{i}_b"], z[f"{i}_r"],
                                   levels) for i, n in enumerate(names)}  # fmt: skip
            return SceneOcclusion(key[0], out, int(z["rays"]), float(z["seconds"]), bool(z["embree"]))
    except (OSError, ValueError, KeyError):  # a damaged or foreign file: computed again
        return None


def _save_disk(key: tuple, occ: SceneOcclusion) -> None:
    import contextlib

    from relightviewer.lighting.memo import write_npz_atomically

    path = _disk_path(key)
    if path is None:
        return
    if len({t.levels for t in occ.parts.values()}) > 1:  # the file holds one level for every part
        return
    arrays = {"names": np.array(list(occ.parts)), "rays": occ.rays, "seconds": occ.seconds, "embree": occ.embree,
              "levels": occ.levels}  # fmt: skip
    for i, t in enumerate(occ.parts.values()):
        arrays.update({f"{i}_p": t.positions, f"{i}_n": t.normals, f"{i}_uv": t.uvs, f"{i}_i": t.indices,
                       f"{i}_b": t.visibility, f"{i}_r": t.refined})  # fmt: skip
    # a read-only or full cache folder only costs the next run the computation
    if write_npz_atomically(path, arrays, ".occlusion-"):
        with contextlib.suppress(OSError):  # this mesh's files from other code versions
            for old in path.parent.glob("v*-" + path.name.split("-", 2)[2]):
                if old != path:
                    old.unlink(missing_ok=True)


def scene_occlusion(parts, progress: ProgressFn | None = None, *, samples: int = OCCLUSION_SAMPLES,
                    levels: int | None = None) -> SceneOcclusion:  # fmt: skip
    """:func:`compute_occlusion`, cached by :func:`mesh_digest` (and the ray count and
    refinement ``levels``, default :data:`OCCLUSION_LEVELS`) in memory and on disk
    (:func:`cache_dir`), so a model opened again is occluded at once (worker-safe)."""
    parts = list(parts)
    levels = OCCLUSION_LEVELS if levels is None else int(levels)
    key = (mesh_digest(parts), ray_count(samples), levels)
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            report(progress, 1.0, "occlusion (cached)")
            return hit
    occ = _load_disk(key, parts)
    if occ is None:
        occ = compute_occlusion(parts, samples=samples, levels=levels, progress=progress)
        _save_disk(key, occ)
    else:
        report(progress, 1.0, "occlusion (from the cache folder)")
    with _CACHE_LOCK:
        _CACHE[key] = occ
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return occ


_RADIANCE_CACHE: OrderedDict[tuple, tuple] = OrderedDict()
#: Cube maps are box-averaged to about this many texels per cell before the cells are summed
#: (a 32² cube for 256 cells, a 128² one for 4096).
_TEXELS_PER_CELL = 24


def _small_cube(cube: np.ndarray, target: int) -> np.ndarray:
    c = np.asarray(cube, np.float64)
    size = c.shape[1]
    k = 1
    while size % (2 * k) == 0 and size // (2 * k) >= target:
        k *= 2
    return c.reshape(6, size // k, k, size // k, k, 3).mean(axis=(2, 4)) if k > 1 else c


def ray_radiance(cube: np.ndarray, env_rot=None, count: int = OCCLUSION_SAMPLES, levels: int = 0) -> np.ndarray:
    """``L_j`` (module docstring): the mean radiance of a cube map over each cell of the finest of
    ``levels`` refinements of ``count`` world directions (:func:`direction_levels`).

    Parameters
    ----------
    cube : (6, N, N, 3) float
        Radiance in probe axes (OpenGL face order).
    env_rot : (3, 3) array, optional
        The renderer's ``u_env_rot``: world direction → probe direction (identity when omitted).
    count : int
        Directions of :func:`ray_directions` at level 0.
    levels : int
        Refinement levels (:data:`REFINE_LEVELS`; 0: the level-0 cells).

    Returns
    -------
    (count · 4^levels, 3) float64.  A cell holds every texel (of the cube box-averaged to
    ~:data:`_TEXELS_PER_CELL` texels a cell) nearer to its direction than to any other (a
    Voronoi cell on the sphere, texels weighted by their solid angle); the cells are equal in
    area, so the sums over them weigh each mean alike.
    """
    from scipy.spatial import cKDTree

    from relightviewer.probe.layouts import cube_directions, cube_solid_angles

    dirs = direction_levels(count, levels).dirs[-1]
    cells = len(dirs)
    small = _small_cube(cube, max(32, math.ceil(math.sqrt(_TEXELS_PER_CELL * cells / 6))))
    size = small.shape[1]
    rot = np.eye(3) if env_rot is None else np.asarray(env_rot, np.float64)
    key = (size, cells)
    with _CACHE_LOCK:
        geometry = _RADIANCE_CACHE.get(key)
    if geometry is None:
        geometry = (cube_directions(size).reshape(-1, 3), cube_solid_angles(size).reshape(-1), cKDTree(dirs))
        with _CACHE_LOCK:
            _RADIANCE_CACHE[key] = geometry
            while len(_RADIANCE_CACHE) > 4:
                _RADIANCE_CACHE.popitem(last=False)
    probe_dirs, omega, tree = geometry
    world = probe_dirs @ rot  # rows: R^T · d (u_env_rot takes world to probe)
    cell = tree.query(world)[1]
    weight = np.bincount(cell, omega, minlength=cells)
    radiance = small.reshape(-1, 3)
    out = np.stack([np.bincount(cell, omega * radiance[:, c], minlength=cells) for c in range(3)], axis=1)
    empty = weight <= 0
    out[~empty] /= weight[~empty, None]
    if empty.any():  # a cell smaller than a texel: the texel it lies in
        out[empty] = radiance[np.argmax(dirs[empty] @ world.T, axis=1)]
    return out


def occlusion_factor(radiance, visibility, normals, refined=None, levels: int = 0, *, chunk: int = 1024) -> np.ndarray:
    """The open share of the diffuse light (module docstring), the numpy reference: per point
    the finest cells' visibility ``V_j`` (the level-0 bit of ``j``'s cell ``r`` flipped at the
    ``refined`` pairs) and cosine ``c_j = max(0, n·ω_j)`` where ``n·ω_r > 0`` (0 in a cell whose
    centre faces away: its ray, and so its children's bits, came from the other side),

        f = Σ_j V_j c_j L_j / Σ_j c_j L_j .

    ``radiance`` (R·4^levels, 3): :func:`ray_radiance` with the same ``levels``; ``visibility``
    (N, R / 32) uint32: the bits; ``refined`` (E, 2): :attr:`PartTransfer.refined` (none when
    omitted); ``normals`` (N, 3): the side drawn.  Returns (N, 3) float64; 1 where the hemisphere
    is black.  Dense: what :class:`OpenShares` computes fast.
    """
    visibility = np.asarray(visibility, np.uint32)
    normals = np.asarray(normals, np.float64)
    tree = direction_levels(32 * visibility.shape[1], levels)
    radiance = np.asarray(radiance, np.float64)
    refined = np.zeros((0, 2), np.int64) if refined is None else np.asarray(refined, np.int64).reshape(-1, 2)
    out = np.ones((len(normals), 3))
    for start in range(0, len(normals), chunk):
        sl = slice(start, min(len(normals), start + chunk))
        c = np.maximum(normals[sl] @ tree.dirs[-1].T, 0.0) * ((normals[sl] @ tree.dirs[0].T) > 0.0)[:, tree.root]
        v = _fine_bits(visibility[sl], refined, sl, tree)
        lit = c @ radiance
        seen = (c * v) @ radiance
        ok = lit > 0
        out[sl] = np.where(ok, seen / np.where(ok, lit, 1.0), 1.0)
    return out


def cell_radius(tree: DirectionLevels, level: int | None = None) -> np.ndarray:
    """(R,) float64: each level-0 cell's angular radius, the largest angle from its direction to
    one of its finest cells' (or its cells' at ``level``) (radians, a hair more so the test
    ``n·ω_r ≥ sin ρ_r`` is safe)."""
    level = len(tree.dirs) - 1 if level is None else int(level)
    root = _level_root(tree, level)
    radius = np.zeros(len(tree.dirs[0]))
    cos = np.clip((tree.dirs[level] * tree.dirs[0][root]).sum(axis=1), -1.0, 1.0)
    np.maximum.at(radius, root, np.arccos(cos))
    return np.minimum(radius + 1e-6, np.pi / 2)


def _level_root(tree: DirectionLevels, level: int) -> np.ndarray:
    """(R·4^level,) int64: each cell's ancestor at level 0."""
    root = np.arange(len(tree.dirs[level]))
    for m in range(level, 0, -1):
        root = tree.parent[m][root]
    return root


def _fine_bits(words, refined, rows: slice, tree: DirectionLevels) -> np.ndarray:
    """(n, R·4^L) bool: the finest cells' visibility of the points ``rows`` (``words`` their
    level-0 bits): the root's bit, flipped at the ``refined`` pairs of these points."""
    v = unpack_bits(words)[:, tree.root]
    own = (refined[:, 0] >= rows.start) & (refined[:, 0] < rows.stop)
    v[refined[own, 0] - rows.start, refined[own, 1]] ^= True
    return v


class OpenShares:
    """Both sides' open shares of a part's vertices for any lighting: the numbers of
    :func:`occlusion_factor`, fast enough to redo on every lighting or rotation step.

    Per side, a vertex whose cells facing it are all open (an open roof) is 1 and one
    whose are all blocked (a closed model's inside) is 0 whatever the light; for the others the
    sums are split by level-0 cell ``r``, and what an open cell gives depends only on the normal
    ``n``: ``n·M_r`` for a cell wholly in front (``n·ω_r ≥ sin ρ_r``, ``ρ_r`` its angular
    radius: :func:`cell_radius`; ``M_r = Σ_{j∈r} ω_j L_j``, its finest cells' first moment: the
    cosine is linear there) — a 0/1 float32 matrix (V × R) per side — and ``n·M_r(S)`` for a cell
    the tangent plane may cut, ``S`` its children in front of ``n``.  Normals cut a cell in few
    distinct ways, so the moments are kept once per distinct ``(r, S)`` (a sparse matrix over the
    finest cells) and a vertex picks its open ones (~17 entries a side, not its ~270 children);
    a refined child adds ``± c_j L_j`` (its bit flipped from its cell's; sparse).  So a new
    lighting costs the moments, two dense products and three sparse ones per side.
    """

    def __init__(self, transfer) -> None:
        from relightviewer.cores import single_threaded_blas

        with single_threaded_blas():  # small products: a BLAS pool's threads would only spin
            self._build(transfer)

    def _build(self, transfer) -> None:
        from scipy.sparse import csr_matrix

        normals = np.asarray(transfer.normals, np.float32)
        self.tree = tree = direction_levels(transfer.rays, transfer.levels)
        count, fine = len(tree.dirs[0]), tree.fine
        refined = np.asarray(transfer.refined, np.int64).reshape(-1, 2)
        if len(refined) > 1:
            key = refined[:, 0] * fine + refined[:, 1]
            if (np.diff(key) <= 0).any():  # sorted and unique (PartTransfer.refined), else made so
                key = np.unique(key)
                refined = np.stack([key // fine, key % fine], axis=1)
        # each level-0 cell's finest cells in index order (R, K), -1 past its last
        order = np.argsort(tree.root, kind="stable")
        children = np.bincount(tree.root, minlength=count)
        starts = np.concatenate([[0], np.cumsum(children)[:-1]])
        slots = np.arange(int(children.max()))
        kids = np.where(slots < children[:, None], order[np.minimum(starts[:, None] + slots, len(order) - 1)], -1)
        sin_r = np.sin(cell_radius(tree))
        bits = unpack_bits(transfer.visibility)  # (V, R)
        has_flip = np.zeros(len(normals), bool)
        has_flip[refined[:, 0]] = True
        flip_v, flip_j = np.ascontiguousarray(refined[:, 0]), np.ascontiguousarray(refined[:, 1])
        fine_dirs = tree.dirs[-1].astype(np.float32)
        uniq, uid = np.unique(normals, axis=0, return_inverse=True)  # the distinct normals
        uid = uid.reshape(-1)
        self.uniq = uniq
        self.const = np.ones((len(normals), 2), np.float32)
        self.rows, self.uid, self.whole_open, self.whole = [], [], [], []
        self.cut, self.cut_lit, self.pick, self.flips = [], [], [], []
        # the refined children, both sides alike: cosine c_j (float32), the level-0 cell's bit
        flip_r = tree.root[flip_j]
        flip_dot = _dot_rows(normals, fine_dirs, flip_j, flip_v)
        flip_open = bits.reshape(-1)[flip_v * count + flip_r]
        flip_ur = uid[flip_v] * count + flip_r
        cos0 = uniq.astype(np.float64) @ tree.dirs[0].T  # (U, R)
        for side, sign in enumerate((1.0, -1.0)):
            # sign·cos0 ≥ sin ρ and sign·cos0 > 0, the negation exact: no (U, R) product to make
            whole = cos0 >= sin_r if sign > 0 else cos0 <= -sin_r
            # the cell's centre faces this side: its ray was cast from it
            faces = cos0 > 0.0 if sign > 0 else cos0 < 0.0
            facing = faces[uid]
            closed = ~(bits & facing).any(axis=1) & ~has_flip
            wide = ~((~bits) & facing).any(axis=1) & ~has_flip
            self.const[closed, side] = 0.0
            rows = np.nonzero(~closed & ~wide)[0]
            self.rows.append(rows)
            self.uid.append(uid[rows])
            self.whole.append(whole.astype(np.float32))
            self.whole_open.append((whole[uid[rows]] & bits[rows]).astype(np.float32))
            # K_r(n) = n·M_r(S): the moment of the children S of cut cell r in front of n.  Many
            # normals cut a cell alike: one row of moments per distinct (cell, front children)
            used = np.zeros(len(uniq), bool)
            used[uid[rows]] = True
            cut = faces & ~whole & used[:, None]
            ui, rc = np.nonzero(cut)
            words = _front_children(uniq, sign, ui, rc, kids, children, fine_dirs)  # (P, W) uint64
            subset, rep, which = _unique_rows(np.column_stack([rc.astype(np.uint64), words]), kids.shape[1])
            front = np.unpackbits(words[rep].view(np.uint8), axis=1, count=kids.shape[1], bitorder="little")
            d, slot = np.nonzero(front)  # each distinct subset's children (its representative pair's)
            self.cut.append(csr_matrix((np.ones(len(d), np.float32), (d, kids[rc[rep[d]], slot])),
                                       shape=(len(subset), fine)))  # fmt: skip
            self.cut_lit.append(csr_matrix((np.ones(len(ui), np.float32), (ui, which)), shape=(len(uniq), len(subset))))
            # which subsets each vertex sums: its open cut cells (its normal's cut pairs, which
            # are contiguous in (ui, rc), in cell order)
            vi, pair = _runs(np.bincount(ui, minlength=len(uniq)), uid[rows])
            open_ = bits.reshape(-1)[rows[vi] * count + rc[pair]]
            vi, pair = vi[open_], pair[open_]
            self.pick.append(csr_matrix((np.ones(len(vi), np.float32), (vi, which[pair])),
                                        shape=(len(rows), len(subset))))  # fmt: skip
            # the refined children in front: + c_j where open and its cell is not, − c_j else
            local = np.full(len(normals), -1, np.int32)
            local[rows] = np.arange(len(rows))
            local = local[flip_v]
            keep = (local >= 0) & faces.reshape(-1)[flip_ur] & (flip_dot > 0.0 if sign > 0 else flip_dot < 0.0)
            cf = flip_dot[keep] if sign > 0 else -flip_dot[keep]  # sign · c_j, exact
            cf = np.where(flip_open[keep], -cf, cf)
            # in vertex order, then cell (as `refined`): the CSR arrays directly
            indptr = np.concatenate([[0], np.cumsum(np.bincount(local[keep], minlength=len(rows)))])
            self.flips.append(csr_matrix((cf, flip_j[keep], indptr), shape=(len(rows), fine)))

    @property
    def entries(self) -> int:
        """Stored sparse entries (both sides): the cut cells' children and the refined flips."""
        return int(sum(m.nnz for m in (*self.cut, *self.cut_lit, *self.pick, *self.flips)))

    def __call__(self, radiance: np.ndarray) -> np.ndarray:
        """(V, 2, 3) float32: front and back open shares, in vertex order, for the finest cells'
        ``radiance`` (:func:`ray_radiance` with the transfer's levels)."""
        tree = self.tree
        radiance = np.asarray(radiance, np.float64)
        count = len(tree.dirs[0])
        # M_r (R, 3 axes, 3 channels): each level-0 cell's first moment of its finest cells
        moment = np.stack([np.bincount(tree.root, tree.dirs[-1][:, k] * radiance[:, ch], minlength=count)
                           for k in range(3) for ch in range(3)], axis=1).astype(np.float32)  # fmt: skip
        out = np.repeat(self.const[:, :, None], 3, axis=2)
        rad32 = radiance.astype(np.float32)
        weighted = (tree.dirs[-1][:, :, None] * radiance[:, None, :]).reshape(-1, 9).astype(np.float32)  # ω_j L_j
        for side, sign in enumerate((1.0, -1.0)):
            rows = self.rows[side]
            if not len(rows):
                continue
            uid, n = self.uid[side], sign * self.uniq
            m_cut = self.cut[side] @ weighted  # (D, 9): each distinct cut subset's moment
            lit = (self.whole[side] @ moment + self.cut_lit[side] @ m_cut).reshape(-1, 3, 3)
            lit = np.einsum("uk,ukc->uc", n, lit)[uid]
            seen = (self.whole_open[side] @ moment + self.pick[side] @ m_cut).reshape(-1, 3, 3)
            seen = np.einsum("mk,mkc->mc", n[uid], seen) + self.flips[side] @ rad32
            ok = lit > 0
            out[rows, side] = np.clip(np.where(ok, seen / np.where(ok, lit, 1.0), 1.0), 0.0, 1.0)
        return out


def _runs(count: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(i, k)``: for each ``i`` the entries ``k`` of run ``which[i]`` of a list made of runs of
    ``count`` entries (in order), ``i`` ascending, ``k`` ascending within it."""
    start = np.cumsum(count) - count
    n = count[which]
    i = np.repeat(np.arange(len(which)), n)
    return i, np.arange(len(i)) - np.repeat(np.cumsum(n) - n - start[which], n)


def _front_children(uniq, sign: float, ui, rc, kids, children, fine_dirs) -> np.ndarray:
    """(P, W) uint64: for each (normal ``uniq[ui]``, level-0 cell ``rc``) pair, bit ``s`` set
    where the cell's child at slot ``s`` (``kids``) is in front of ``sign``·normal: ``sign ·
    n·ω_j > 0`` in float32 summed x, y, z in turn (the einsum's numbers).  One matrix product
    per cell; the few products within 1e-5 of 0, where its rounding could flip the sign, are
    summed in that order again."""
    words = np.zeros((len(ui), 8 * ((kids.shape[1] + 63) // 64)), np.uint8)
    by_cell = np.argsort(rc, kind="stable")
    bounds = np.searchsorted(rc[by_cell], np.arange(len(children) + 1))
    for r in np.nonzero(bounds[1:] > bounds[:-1])[0]:
        sel = by_cell[bounds[r] : bounds[r + 1]]
        n = uniq[ui[sel]]
        d = fine_dirs[kids[r, : children[r]]]
        dot = sign * (n @ d.T)  # (n_r, K_r)
        i, k = np.nonzero(np.abs(dot) < 1e-5)
        if len(i):
            dot[i, k] = sign * _sum_xyz(n[i, c] * d[k, c] for c in range(3))
        words[sel, : (children[r] + 7) // 8] = np.packbits(dot > 0.0, axis=1, bitorder="little")
    return words.view("<u8").astype(np.uint64)


def _dot_rows(a: np.ndarray, dirs: np.ndarray, j: np.ndarray, i: np.ndarray | None = None) -> np.ndarray:
    """``a[i] · dirs[j]`` row by row, summed x, y, z in turn (float32: the same numbers as
    ``np.einsum("ij,ij->i", a[i], dirs[j])``), one column at a time.  ``i`` omitted: every row
    of ``a`` in turn; ``j`` (n,), or (n, K): each row of ``a`` against K directions (-1 takes the
    last)."""
    if j.ndim == 2:
        return _sum_xyz(a[:, k, None] * np.take(dirs[:, k], j) for k in range(3))
    if i is None:
        return _sum_xyz(a[:, k] * np.take(dirs[:, k], j) for k in range(3))
    return _sum_xyz(np.take(a[:, k], i) * np.take(dirs[:, k], j) for k in range(3))


def _sum_xyz(terms) -> np.ndarray:
    """``(t_x + t_y) + t_z`` of three arrays, in that order, into the first."""
    out = None
    for t in terms:
        out = t if out is None else np.add(out, t, out=out)
    return out


def _unique_rows(rows: np.ndarray, bits_last: int):
    """``np.unique(rows, axis=0, return_index=True, return_inverse=True)`` of (n, 2) uint64 rows
    whose first column is < 256 and last below ``2 ** bits_last``: one 64-bit key per row where
    that fits (the same order: lexicographic), else numpy's row-wise unique."""
    if rows.shape[1] == 2 and bits_last <= 56 and (not len(rows) or rows[:, 0].max() < 256):
        key = (rows[:, 0] << np.uint64(56)) | rows[:, 1]
        _, rep, which = np.unique(key, return_index=True, return_inverse=True)
        return rows[rep], rep, which.reshape(-1)
    subset, rep, which = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    return subset, rep, which.reshape(-1)


def _isin_sorted(values: np.ndarray, sorted_keys: np.ndarray) -> np.ndarray:
    """``np.isin`` for a sorted, unique key array (binary search)."""
    if not len(sorted_keys):
        return np.zeros(len(values), bool)
    i = np.minimum(np.searchsorted(sorted_keys, values), len(sorted_keys) - 1)
    return sorted_keys[i] == values
