"""The model's occlusion of its own environment, precomputed once per mesh (GL-free).

Precomputed visibility for diffuse surfaces, in the form the renderer needs to *scale* whatever
diffuse model the lighting session chose (SH9, the exact irradiance cube, a given diffuse probe).
The environment is cut into ``R`` cells around fixed **world** directions ``ω_r`` (a Fibonacci
sphere, :func:`ray_directions`); every vertex ``x`` with normal ``n`` stores one bit per direction,

    V_r(x) = 1  where the ray from ``x`` towards ``ω_r`` escapes the scene (every part, the ground
                included), cast from the side of the surface that ``ω_r`` faces,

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

Rays are cast with trimesh, through Intel Embree (``embreex``, its any-hit occlusion query) where
installed.  Long triangles are first split (midpoints, attributes interpolated) until no edge is
longer than ``max_edge``, then split further, level by level, where their corners' bits differ
(:func:`compute_occlusion`): the occlusion under eaves varies over a wall, and it is stored per
vertex.

The result depends only on the meshes: it is cached by a digest of the parts' positions,
normals, uvs and indices (:func:`scene_occlusion`: in memory and in :func:`cache_dir` on disk),
so changing the probe, its rotation, a blend or the time of day recomputes nothing — the
renderer re-averages the environment over the world cells instead (:func:`ray_radiance`) — and
a model opened again is occluded at once.
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from relightviewer.errors import InputError
from relightviewer.progress import ProgressFn, report

__all__ = [
    "MAX_RAYS",
    "OCCLUSION_SAMPLES",
    "PartTransfer",
    "SceneOcclusion",
    "cache_dir",
    "compute_occlusion",
    "mesh_digest",
    "occlusion_factor",
    "pack_bits",
    "ray_count",
    "ray_directions",
    "ray_radiance",
    "scene_occlusion",
    "subdivide",
    "unpack_bits",
    "visibility_bits",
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
_RAY_CHUNK = 1 << 18
#: Rays cast first per vertex (spread over the sphere): a side all of whose probe rays hit (a
#: closed building's inside) is taken as enclosed, its other rays not cast.
PROBE_RAYS = 32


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
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    visibility: np.ndarray

    @property
    def rays(self) -> int:
        """``R``, the number of world directions."""
        return 32 * int(self.visibility.shape[1])


@dataclass(frozen=True, eq=False)
class SceneOcclusion:
    """A scene's occlusion: a :class:`PartTransfer` per part name, and what it cost."""

    key: str
    parts: dict
    rays: int
    seconds: float
    embree: bool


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
    (any hit, ~4x trimesh's ``intersects_any``) where installed, else trimesh's intersector."""

    def __init__(self, positions, indices, points, normals, offset: float) -> None:
        self.caster, self.embree = _intersector(positions, indices)
        wrap = getattr(self.caster, "_scene", None)
        self.scene = getattr(wrap, "scene", None) if self.embree else None
        origin, scale = (wrap.origin, wrap.scale) if self.scene is not None else (0.0, 1.0)
        # (2, N, 3): the origins off the front (+normal) and the back side, in Embree's frame
        sides = np.stack([points + offset * normals, points - offset * normals])
        self.origins = ((sides - origin) * scale).astype(np.float32)

    def hits(self, vi: np.ndarray, side: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(len(vi),) bool: the rays ``dirs`` (float32) from vertex ``vi``'s ``side`` (0 front,
        1 back) hit anything."""
        o = self.origins[side, vi]
        if self.scene is not None:
            return self.scene.run(o, dirs, query="OCCLUDED") != -1
        return self.caster.intersects_any(o.astype(np.float64), dirs.astype(np.float64))


def pack_bits(open_: np.ndarray) -> np.ndarray:
    """(N, R) bool → (N, R / 32) uint32, ray ``r`` in bit ``r % 32`` of word ``r // 32``."""
    packed = np.packbits(np.asarray(open_, bool), axis=1, bitorder="little")  # (N, R / 8)
    return np.ascontiguousarray(packed).view("<u4").astype(np.uint32)


def unpack_bits(words: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pack_bits`: (N, W) uint32 → (N, 32·W) bool."""
    w = np.asarray(words, np.uint32)
    return ((w[..., None] >> np.arange(32, dtype=np.uint32)) & 1).astype(bool).reshape(len(w), -1)


def visibility_bits(points, normals, occluder_positions, occluder_indices, *, samples: int = OCCLUSION_SAMPLES,
                    offset: float, progress: ProgressFn | None = None) -> tuple[np.ndarray, bool, int]:  # fmt: skip
    """The visibility bits (module docstring) at ``points`` with unit ``normals``.

    Parameters
    ----------
    points, normals : (N, 3) float
        World positions and unit normals.
    occluder_positions, occluder_indices : (M, 3) float, (T, 3) int
        Every triangle that can block a ray (all parts together).
    samples : int
        World directions, rounded by :func:`ray_count`.
    offset : float
        Ray origins start this far off the surface (world units), past its own triangle.

    Returns
    -------
    (N, R / 32) uint32, whether Embree cast the rays, and how many rays were cast.
    """
    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    count = ray_count(samples)
    dirs = ray_directions(count)
    n = len(points)
    open_ = np.zeros((n, count), bool)
    if n == 0:
        return pack_bits(open_), False, 0
    caster = _Caster(np.asarray(occluder_positions, np.float64), np.asarray(occluder_indices, np.int64), points,
                     normals, offset)  # fmt: skip
    dirs32 = dirs.astype(np.float32)
    probe = np.zeros(count, bool)
    probe[:: max(1, count // PROBE_RAYS)] = True
    per_chunk = max(1, _RAY_CHUNK // count)
    rays = 0
    for start in range(0, n, per_chunk):
        stop = min(n, start + per_chunk)
        back = normals[start:stop] @ dirs.T < 0.0  # (c, R): the side each ray leaves from
        # a few well-spread rays first: a side whose probe rays all hit sees only the model (a
        # closed building's inside): its other rays stay blocked without being cast
        hit = np.zeros(back.shape, bool)
        vi, di = np.nonzero(np.broadcast_to(probe, back.shape))
        hit[vi, di] = caster.hits(vi + start, back[vi, di].view(np.uint8), dirs32[di])
        rays += len(vi)
        hp, bp = hit[:, probe], back[:, probe]
        closed_front = np.all(hp | bp, axis=1) & (~bp).any(axis=1)
        closed_back = np.all(hp | ~bp, axis=1) & bp.any(axis=1)
        closed = np.where(back, closed_back[:, None], closed_front[:, None])
        vi, di = np.nonzero(~probe[None] & ~closed)
        hit[vi, di] = caster.hits(vi + start, back[vi, di].view(np.uint8), dirs32[di])
        rays += len(vi)
        open_[start:stop] = ~(hit | closed)
        report(progress, stop / n, "casting occlusion rays")
    return pack_bits(open_), caster.embree, rays


def compute_occlusion(parts, *, samples: int = OCCLUSION_SAMPLES, max_edge: float | None = None,
                      min_edge: float | None = None, progress: ProgressFn | None = None) -> SceneOcclusion:  # fmt: skip
    """Re-mesh every part and compute its visibility bits against all parts, finer where they vary.

    Every part is first split (:func:`subdivide`) until no edge is longer than ``max_edge``
    (default :data:`MAX_EDGE_FRACTION` of the diagonal of the non-ground parts' bounds); then,
    level by level, a triangle is split 1 → 4 at its edge midpoints (one vertex per edge, shared
    by the triangles on both sides) while its corners' bits differ in more than
    :data:`SPLIT_BITS` directions and its longest edge is longer than ``min_edge`` (default
    :data:`MIN_EDGE_FRACTION` of the diagonal): the eave's shadow line on a wall gets short
    edges, an open roof keeps long ones.  A part named ``ground`` gets three times both lengths.
    """
    from relightviewer.progress import sub_range

    start = time.perf_counter()
    parts = list(parts)
    if not parts:
        raise InputError("no parts to compute occlusion for")
    solid = [p for p in parts if p.name != "ground"] or parts
    lo = np.min([np.asarray(p.positions).min(axis=0) for p in solid], axis=0)
    hi = np.max([np.asarray(p.positions).max(axis=0) for p in solid], axis=0)
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    edge = diag * MAX_EDGE_FRACTION if max_edge is None else float(max_edge)
    fine = min(edge, diag * MIN_EDGE_FRACTION if min_edge is None else float(min_edge))
    occ_pos = np.concatenate([np.asarray(p.positions, np.float64) for p in parts])
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    occ_idx = np.concatenate([np.asarray(p.indices, np.int64).reshape(-1, 3) + o for p, o in zip(parts, offsets)])
    scale = [3.0 if p.name == "ground" else 1.0 for p in parts]
    meshes = [subdivide(p.positions, p.normals, p.uvs, p.indices, edge * k) for p, k in zip(parts, scale)]
    report(progress, 0.05, "splitting long triangles")
    # one vertex table for the scene: attributes (position, normal, uv), ray origin, bits
    attrs = np.concatenate([np.concatenate([m[0], m[1], m[2]], axis=1) for m in meshes]).astype(np.float32)
    points = np.concatenate([_inside(m[0], m[3]) for m in meshes])
    base = np.cumsum([0] + [len(m[0]) for m in meshes[:-1]])
    tris = np.concatenate([m[3].astype(np.int64) + o for m, o in zip(meshes, base)])
    tri_part = np.concatenate([np.full(len(m[3]), i) for i, m in enumerate(meshes)])
    min_len = np.asarray(scale)[tri_part] * fine
    words = ray_count(samples) // 32
    bits = np.zeros((0, words), np.uint32)
    embree, rays, level = False, 0, 0
    while True:
        new = slice(len(bits), len(attrs))
        normals = attrs[new, 3:6].astype(np.float64)
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 0, normals / np.maximum(length, 1e-30), [[0.0, 1.0, 0.0]])
        b, embree, r = visibility_bits(points[new], normals, occ_pos, occ_idx, samples=samples, offset=1e-4 * diag,
                                       progress=sub_range(progress, 0.05 + 0.9 * (1 - 0.5 ** level),
                                                          0.05 + 0.9 * (1 - 0.5 ** (level + 1))))  # fmt: skip
        bits, rays, level = np.concatenate([bits, b]), rays + r, level + 1
        split = _to_split(attrs, bits, tris, min_len)
        if not split.any():
            break
        attrs, points, tris, tri_part, min_len = _split(attrs, points, tris, tri_part, min_len, split)
    out = {}
    for i, p in enumerate(parts):
        t = tris[tri_part == i]
        used, inverse = np.unique(t.reshape(-1), return_inverse=True)
        a = attrs[used]
        out[p.name] = PartTransfer(np.ascontiguousarray(a[:, :3]), np.ascontiguousarray(a[:, 3:6]),
                                   np.ascontiguousarray(a[:, 6:8]), inverse.reshape(-1, 3).astype(np.uint32),
                                   bits[used])  # fmt: skip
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


def _split(attrs, points, tris, tri_part, min_len, split):
    """Split the ``split`` triangles 1 → 4 at their edge midpoints, one new vertex per edge."""
    t = tris[split]
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])  # (3S, 2): e01, e12, e20
    key = np.sort(edges, axis=1)
    uniq, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    mid = (attrs[uniq[:, 0]].astype(np.float64) + attrs[uniq[:, 1]]) / 2.0
    n = mid[:, 3:6]
    length = np.linalg.norm(n, axis=1, keepdims=True)
    mid[:, 3:6] = np.where(length > 0, n / np.maximum(length, 1e-30), n)
    # the ray origin: a twentieth of the way into the triangle it was first made for
    owner = t[first % len(t)]
    centroid = attrs[owner][:, :, :3].astype(np.float64).mean(axis=1)
    origin = mid[:, :3] + 0.05 * (centroid - mid[:, :3])
    ids = len(attrs) + inverse
    s = len(t)
    m01, m12, m20 = ids[:s], ids[s:2 * s], ids[2 * s:]
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    children = np.concatenate([np.stack([a, m01, m20], 1), np.stack([m01, b, m12], 1),
                               np.stack([m20, m12, c], 1), np.stack([m01, m12, m20], 1)])  # fmt: skip
    keep = ~split
    return (np.concatenate([attrs, mid.astype(np.float32)]), np.concatenate([points, origin]),
            np.concatenate([tris[keep], children]), np.concatenate([tri_part[keep], np.tile(tri_part[split], 4)]),
            np.concatenate([min_len[keep], np.tile(min_len[split], 4)]))  # fmt: skip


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
_DISK_VERSION = 4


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
    return folder / f"v{_DISK_VERSION}-{code_fingerprint()[:12]}-{key[0]}-{key[1]}.npz"


def _load_disk(key: tuple, parts) -> SceneOcclusion | None:
    path = _disk_path(key)
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            names = [str(n) for n in z["names"]]
            if names != [p.name for p in parts]:
                return None
            out = {n: PartTransfer(z[f"{i}_p"], z[f"{i}_n"], z[f"{i}_uv"], z[f"{i}_i"], z[f"{i}_b"])
                   for i, n in enumerate(names)}  # fmt: skip
            return SceneOcclusion(key[0], out, int(z["rays"]), float(z["seconds"]), bool(z["embree"]))
    except (OSError, ValueError, KeyError):  # a damaged or foreign file: computed again
        return None


def _save_disk(key: tuple, occ: SceneOcclusion) -> None:
    import os
    import tempfile

    path = _disk_path(key)
    if path is None:
        return
    arrays = {"names": np.array(list(occ.parts)), "rays": occ.rays, "seconds": occ.seconds, "embree": occ.embree}
    for i, t in enumerate(occ.parts.values()):
        arrays.update({f"{i}_p": t.positions, f"{i}_n": t.normals, f"{i}_uv": t.uvs, f"{i}_i": t.indices,
                       f"{i}_b": t.visibility})  # fmt: skip
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".occlusion-", suffix=".npz", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
        tmp = None
        for old in path.parent.glob(f"v*-{key[0]}-{key[1]}.npz"):  # this mesh from other code versions
            if old != path:
                old.unlink(missing_ok=True)
    except OSError:  # a read-only or full cache folder only costs the next run the computation
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def scene_occlusion(parts, progress: ProgressFn | None = None, *, samples: int = OCCLUSION_SAMPLES) -> SceneOcclusion:
    """:func:`compute_occlusion`, cached by :func:`mesh_digest` in memory and on disk
    (:func:`cache_dir`), so a model opened again is occluded at once (worker-safe)."""
    parts = list(parts)
    key = (mesh_digest(parts), ray_count(samples))
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            report(progress, 1.0, "occlusion (cached)")
            return hit
    occ = _load_disk(key, parts)
    if occ is None:
        occ = compute_occlusion(parts, samples=samples, progress=progress)
        _save_disk(key, occ)
    else:
        report(progress, 1.0, "occlusion (from the cache folder)")
    with _CACHE_LOCK:
        _CACHE[key] = occ
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return occ


_RADIANCE_CACHE: OrderedDict[tuple, np.ndarray] = OrderedDict()
#: Cube maps are box-averaged to at most this size before the cells are averaged (a cell is
#: ~0.05 sr: some 25 texels of a 32² cube).
_RADIANCE_CUBE = 32


def _small_cube(cube: np.ndarray) -> np.ndarray:
    c = np.asarray(cube, np.float64)
    size = c.shape[1]
    k = 1
    while size % (2 * k) == 0 and size // (2 * k) >= _RADIANCE_CUBE:
        k *= 2
    return c.reshape(6, size // k, k, size // k, k, 3).mean(axis=(2, 4)) if k > 1 else c


def ray_radiance(cube: np.ndarray, env_rot=None, count: int = OCCLUSION_SAMPLES) -> np.ndarray:
    """``L_r`` (module docstring): the mean radiance of a cube map over each world direction's cell.

    Parameters
    ----------
    cube : (6, N, N, 3) float
        Radiance in probe axes (OpenGL face order).
    env_rot : (3, 3) array, optional
        The renderer's ``u_env_rot``: world direction → probe direction (identity when omitted).
    count : int
        Directions of :func:`ray_directions`.

    Returns
    -------
    (count, 3) float64.  A cell holds every texel nearer to its direction than to any other
    (a Voronoi cell on the sphere, texels weighted by their solid angle).
    """
    from relightviewer.probe.layouts import cube_directions, cube_solid_angles

    small = _small_cube(cube)
    size = small.shape[1]
    rot = np.eye(3) if env_rot is None else np.asarray(env_rot, np.float64)
    key = (size, int(count))
    with _CACHE_LOCK:
        geometry = _RADIANCE_CACHE.get(key)
    if geometry is None:
        geometry = (cube_directions(size).reshape(-1, 3), cube_solid_angles(size).reshape(-1))
        with _CACHE_LOCK:
            _RADIANCE_CACHE[key] = geometry
            while len(_RADIANCE_CACHE) > 4:
                _RADIANCE_CACHE.popitem(last=False)
    probe_dirs, omega = geometry
    world = probe_dirs @ rot  # rows: R^T · d (u_env_rot takes world to probe)
    dirs = ray_directions(count)
    cell = np.argmax(world @ dirs.T, axis=1)
    weight = np.bincount(cell, omega, minlength=count)
    radiance = small.reshape(-1, 3)
    out = np.stack([np.bincount(cell, omega * radiance[:, c], minlength=count) for c in range(3)], axis=1)
    empty = weight <= 0
    out[~empty] /= weight[~empty, None]
    if empty.any():  # a cell smaller than a texel: the texel it lies in
        out[empty] = radiance[np.argmax(dirs[empty] @ world.T, axis=1)]
    return out


def occlusion_factor(radiance, visibility, normals, *, chunk: int = 8192) -> np.ndarray:
    """The open share of the diffuse light (module docstring): ``Σ V_r c_r L_r / Σ c_r L_r``,
    ``c_r = max(0, n·ω_r)`` — what the renderer hands the shader per vertex and side.

    ``radiance`` (R, 3): :func:`ray_radiance`; ``visibility`` (N, R / 32) uint32: the bits;
    ``normals`` (N, 3): the side drawn.  Returns (N, 3) float32; 1 where the hemisphere is black.
    Float32 in chunks of ``chunk`` vertices (~10 ms per 10 000 vertices here).
    """
    visibility = np.asarray(visibility, np.uint32)
    normals = np.asarray(normals, np.float32)
    rays = 32 * visibility.shape[1]
    dirs = ray_directions(rays).astype(np.float32)
    radiance = np.asarray(radiance, np.float32)
    out = np.ones((len(normals), 3), np.float32)
    for start in range(0, len(normals), chunk):
        sl = slice(start, start + chunk)
        c = np.maximum(normals[sl] @ dirs.T, 0.0)
        bits = np.unpackbits(np.ascontiguousarray(visibility[sl]).view(np.uint8), axis=1, bitorder="little")
        lit = c @ radiance
        seen = (c * bits) @ radiance
        ok = lit > 0
        out[sl] = np.where(ok, seen / np.where(ok, lit, 1.0), 1.0)
    return out
