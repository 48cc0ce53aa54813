"""The model's occlusion of its own environment, precomputed once per mesh (GL-free).

Precomputed radiance transfer for diffuse surfaces (Sloan, Kautz & Snyder 2002), in the form
the renderer needs to *scale* whatever diffuse model the lighting session chose (SH9, the exact
irradiance cube, a given diffuse probe): for every vertex ``x`` with normal ``n`` and for each
side ``s = ±1`` of the surface the **blocked transfer**

    D_k(x, s) = ∫ (1 − V(x, ω)) · max(0, s·n·ω) · Y_k(ω) dω ,       k = 0 … 8 (SH order 2)

where ``V`` is 1 where the ray from ``x`` towards ``ω`` escapes the scene (every part, the ground
included).  With the environment's radiance SH ``L_k`` (world axes) the irradiance the model
blocks is ``Σ_k L_k D_k`` and the unoccluded one ``Σ_k L_k Â_l Y_k(s·n)``; the shader scales
the diffuse light by ``1 − blocked / unoccluded`` (clamped to [0, 1], direct light only: the
light the model reflects onto itself is not added).  Writing the transfer as what is *blocked*
makes a vertex that sees the whole hemisphere exactly 1, whatever the quadrature.

The integral is estimated with ``samples`` cosine-distributed directions per vertex and side (a
Fibonacci spiral on the disk mapped to the hemisphere, the same pattern at every vertex, so the
estimate is smooth rather than noisy); rays are cast with trimesh, through Intel Embree
(``embreex``) where installed.  Long triangles are first split (midpoints, attributes
interpolated) until no edge is longer than ``max_edge`` — the occlusion under eaves varies over
a wall, and it is stored per vertex.

The result depends only on the meshes: it is cached by a digest of the parts' positions,
normals, uvs and indices (:func:`scene_occlusion`: in memory and in :func:`cache_dir` on disk),
so changing the probe, its rotation, a blend or the time of day recomputes nothing — the
renderer rotates the SH instead — and a model opened again is occluded at once.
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
    "OCCLUSION_SAMPLES",
    "PartTransfer",
    "SceneOcclusion",
    "blocked_transfer",
    "cache_dir",
    "compute_occlusion",
    "mesh_digest",
    "occlusion_factor",
    "scene_occlusion",
    "sh_rotation",
    "subdivide",
]

#: Cosine-distributed rays per vertex and side (the Fibonacci pattern's error on a vertex that
#: sees half its hemisphere is ~1 % of the irradiance at 64).
OCCLUSION_SAMPLES = 64
#: Longest triangle edge kept, as a fraction of the diagonal of the model's bounds (the ground
#: part gets three times as long edges: far from the walls its occlusion hardly varies).
MAX_EDGE_FRACTION = 1.0 / 30.0
#: SH band factors Â_l of the clamped cosine (irradiance = Â_l · radiance coefficient).
BAND_FACTORS = np.array([math.pi] + [2.0 * math.pi / 3.0] * 3 + [math.pi / 4.0] * 5)
_RAY_CHUNK = 1 << 18
#: Rays cast first per vertex and side: when all of them hit, the side is taken as enclosed.
PROBE_RAYS = 8


@dataclass(frozen=True, eq=False)
class PartTransfer:
    """One part re-meshed for occlusion, with its blocked transfer per vertex.

    Attributes
    ----------
    positions, normals : (V, 3) float32
    uvs : (V, 2) float32
    indices : (T, 3) uint32
    blocked : (V, 2, 9) float32
        ``D_k`` of the front side (the normal's, index 0) and the back side (index 1).
    """

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    blocked: np.ndarray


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


def _hemisphere_pattern(samples: int) -> np.ndarray:
    """(samples, 3) cosine-distributed unit vectors about +Z (Fibonacci spiral on the disk)."""
    i = np.arange(samples) + 0.5
    r = np.sqrt(i / samples)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    x, y = r * np.cos(phi), r * np.sin(phi)
    return np.stack([x, y, np.sqrt(np.maximum(0.0, 1.0 - x * x - y * y))], axis=1)


def _frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangents (t, b) for unit normals (N, 3)."""
    helper = np.where(np.abs(normals[:, 1:2]) < 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(helper, normals)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(normals, t)


def _directions(pattern: np.ndarray, t: np.ndarray, b: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(c, K, 3) world directions of a hemisphere pattern about each frame (t, b, n)."""
    return pattern[None, :, 0:1] * t[:, None] + pattern[None, :, 1:2] * b[:, None] + pattern[None, :, 2:3] * n[:, None]


def _cast(caster, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """(c, K) bool: whether each ray ``dirs[i, k]`` (c, K, 3) from ``origins[i]`` hits anything."""
    o = np.broadcast_to(origins[:, None], dirs.shape)
    return caster.intersects_any(o.reshape(-1, 3), dirs.reshape(-1, 3)).reshape(dirs.shape[:2])


def _intersector(positions: np.ndarray, indices: np.ndarray):
    import trimesh

    mesh = trimesh.Trimesh(positions, indices, process=False, validate=False)
    if trimesh.ray.has_embree:
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        return RayMeshIntersector(mesh), True
    from trimesh.ray.ray_triangle import RayMeshIntersector

    return RayMeshIntersector(mesh), False


def blocked_transfer(points, normals, occluder_positions, occluder_indices, *, samples: int = OCCLUSION_SAMPLES,
                     offset: float, progress: ProgressFn | None = None) -> tuple[np.ndarray, bool, int]:  # fmt: skip
    """``D_k`` (module docstring) at ``points`` for both sides of ``normals``.

    Parameters
    ----------
    points, normals : (N, 3) float
        World positions and unit normals.
    occluder_positions, occluder_indices : (M, 3) float, (T, 3) int
        Every triangle that can block a ray (all parts together).
    offset : float
        Ray origins start this far off the surface (world units), past its own triangle.

    Returns
    -------
    (N, 2, 9) float32, whether Embree cast the rays, and how many rays were cast.
    """
    from relightviewer.diffuse.sh import sh_basis

    points = np.asarray(points, np.float64)
    normals = np.asarray(normals, np.float64)
    n = len(points)
    pattern = _hemisphere_pattern(int(samples))
    probe_pattern = _hemisphere_pattern(PROBE_RAYS)
    out = np.zeros((n, 2, 9), np.float64)
    if n == 0:
        return out.astype(np.float32), False, 0
    caster, embree = _intersector(np.asarray(occluder_positions, np.float64), np.asarray(occluder_indices, np.int64))
    per_chunk = max(1, _RAY_CHUNK // len(pattern))
    total = 2 * n
    done = rays = 0
    for side_index, side in enumerate((1.0, -1.0)):
        for start in range(0, n, per_chunk):
            sl = slice(start, min(n, start + per_chunk))
            nrm = side * normals[sl]
            t, b = _frames(nrm)
            origin = points[sl] + offset * nrm
            # a few well-spread rays first: a side that sees only the model (a closed building's
            # inside) is wholly blocked — its D is the clamped cosine's own SH, no more rays
            probe = _cast(caster, origin, _directions(probe_pattern, t, b, nrm))
            closed = probe.all(axis=1)
            rays += probe.size
            out[sl, side_index][closed] = BAND_FACTORS * sh_basis(nrm[closed])
            open_ = ~closed
            if open_.any():
                dirs = _directions(pattern, t[open_], b[open_], nrm[open_])
                hit = _cast(caster, origin[open_], dirs)
                rays += hit.size
                d = (math.pi / len(pattern)) * np.einsum("ck,ckj->cj", hit.astype(np.float64), sh_basis(dirs))
                out[np.arange(sl.start, sl.stop)[open_], side_index] = d
            done += sl.stop - sl.start
            report(progress, done / total, "casting occlusion rays")
    return out.astype(np.float32), embree, rays


def compute_occlusion(parts, *, samples: int = OCCLUSION_SAMPLES, max_edge: float | None = None,
                      progress: ProgressFn | None = None) -> SceneOcclusion:  # fmt: skip
    """Re-mesh every part (:func:`subdivide`) and compute its blocked transfer against all parts.

    ``max_edge`` defaults to :data:`MAX_EDGE_FRACTION` of the diagonal of the non-ground parts'
    bounds (three times that on a part named ``ground``).
    """
    start = time.perf_counter()
    parts = list(parts)
    if not parts:
        raise InputError("no parts to compute occlusion for")
    solid = [p for p in parts if p.name != "ground"] or parts
    lo = np.min([np.asarray(p.positions).min(axis=0) for p in solid], axis=0)
    hi = np.max([np.asarray(p.positions).max(axis=0) for p in solid], axis=0)
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    edge = diag * MAX_EDGE_FRACTION if max_edge is None else float(max_edge)
    occ_pos = np.concatenate([np.asarray(p.positions, np.float64) for p in parts])
    offsets = np.cumsum([0] + [len(p.positions) for p in parts[:-1]])
    occ_idx = np.concatenate([np.asarray(p.indices, np.int64).reshape(-1, 3) + o for p, o in zip(parts, offsets)])
    meshes = []
    for p in parts:
        meshes.append(subdivide(p.positions, p.normals, p.uvs, p.indices, edge * (3.0 if p.name == "ground" else 1.0)))
    report(progress, 0.05, "splitting long triangles")
    points = np.concatenate([_inside(m[0], m[3]) for m in meshes])
    normals = np.concatenate([m[1] for m in meshes]).astype(np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.maximum(length, 1e-30), [[0.0, 1.0, 0.0]])
    from relightviewer.progress import sub_range

    blocked, embree, rays = blocked_transfer(points, normals, occ_pos, occ_idx, samples=samples, offset=1e-4 * diag,
                                       progress=sub_range(progress, 0.05, 1.0))  # fmt: skip
    out = {}
    at = 0
    for p, (pos, nrm, uv, idx) in zip(parts, meshes):
        out[p.name] = PartTransfer(pos, nrm, uv, idx, blocked[at:at + len(pos)])
        at += len(pos)
    return SceneOcclusion(mesh_digest(parts), out, rays, time.perf_counter() - start, embree)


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
_DISK_VERSION = 1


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
    folder = cache_dir()
    return None if folder is None else folder / f"v{_DISK_VERSION}-{key[0]}-{key[1]}.npz"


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
                       f"{i}_b": t.blocked})  # fmt: skip
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".occlusion-", suffix=".npz", dir=path.parent)
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except OSError:  # a read-only or full cache folder only costs the next run the computation
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def scene_occlusion(parts, progress: ProgressFn | None = None, *, samples: int = OCCLUSION_SAMPLES) -> SceneOcclusion:
    """:func:`compute_occlusion`, cached by :func:`mesh_digest` in memory and on disk
    (:func:`cache_dir`), so a model opened again is occluded at once (worker-safe)."""
    parts = list(parts)
    key = (mesh_digest(parts), int(samples))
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


def sh_rotation(rotation: np.ndarray) -> np.ndarray:
    """(9, 9) matrix ``M`` with ``Σ_j (M c)_j Y_j(ω) = Σ_j c_j Y_j(R ω)`` for a 3×3 rotation ``R``.

    The renderer's ``u_env_rot`` takes world directions to probe directions; the lighting's SH
    is in probe axes, the transfer in world axes: ``M @ sh`` is the SH in world axes.  Fitted on
    directions that determine order-2 SH exactly (rotations keep each band).
    """
    from relightviewer.diffuse.sh import sh_basis

    i = np.arange(64) + 0.5  # Fibonacci points on the sphere
    z = 1.0 - 2.0 * i / 64
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    a = sh_basis(dirs)
    b = sh_basis(dirs @ np.asarray(rotation, np.float64).T)
    return np.linalg.lstsq(a, b, rcond=None)[0]


def occlusion_factor(sh_irradiance, blocked, normals) -> np.ndarray:
    """The shader's diffuse scale, in numpy (tests): ``clamp(1 − Σ L_k D_k / E_sh(n), 0, 1)``.

    ``sh_irradiance`` (9, 3): irradiance SH in the transfer's axes; ``blocked`` (N, 9): one
    side's ``D_k``; ``normals`` (N, 3): that side's normals.  Returns (N, 3).
    """
    from relightviewer.diffuse.sh import sh_basis

    e = np.asarray(sh_irradiance, np.float64)
    radiance = e / BAND_FACTORS[:, None]
    blocked_e = np.asarray(blocked, np.float64) @ radiance
    open_e = np.maximum(sh_basis(np.asarray(normals, np.float64)) @ e, 1e-30)
    return np.clip(1.0 - blocked_e / open_e, 0.0, 1.0)
