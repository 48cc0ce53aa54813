"""Draw order of a part's triangles: front faces first, back faces after (numpy; moderngl buffers).

With the depth test a closed shell's far side is then rejected before it is shaded, instead of
shaded and overdrawn by the near side drawn after it: on llvmpipe the default building's frame
at 1920×1080 took ~10 % fewer instructions (benchmarks/render.md, 2026-12-21).  Each triangle
is still drawn once, front faces in their own order, so the frame is the same but where a front
and a back face tie in depth (the one drawn first wins).  Nothing is culled: a surface seen from
behind (two-sided shading) is drawn as before.

A triangle is a front face when the eye is on the side its counter-clockwise winding faces,
``((p1 − p0) × (p2 − p0)) · (eye − p0) > 0`` — GL's own front face for a perspective view.

With sun shadows on (``apply(..., sun=SunTaps(...))``) each side is further split into the
triangles that need the shadow-map tap and those that provably do not, drawn with the
shadow-free variant (``draws``): a triangle whose shadow-map footprint lies wholly off the map
(the shader takes such points as lit: ``sun_visibility_at``), and, on a flat diffuse part, one
whose corners' normals, each turned to the eye as the vertex shader turns it, all face away from
the sun (the interpolated sun term ``max(0, n·s)`` is then 0 whatever the visibility).  Both
give the value the tap would: the frame is the same but where two front faces tie in depth
(benchmarks/render.md).
Order: front faces needing the tap, front faces not needing it, then the back faces likewise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FaceOrder", "MAX_TRIANGLES", "SunTaps", "sun_taps"]

#: Parts with more triangles keep their order (the per-frame test and upload would cost more
#: than the overdraw they save).
MAX_TRIANGLES = 200_000


@dataclass(frozen=True)
class SunTaps:
    """What decides whether a triangle needs the shadow-map tap (:meth:`FaceOrder.apply`).

    direction : (3,) world, unit, towards the sun.
    eye : (3,) world, the camera.
    texture_matrix : (4, 4) float32 bytes, world → shadow-map coordinates (``SunProjection.texture_matrix``).
    reach_world : how far the lookup point moves off the surface (the normal offset's two terms), world units.
    reach_texels : how far the filter reads from the lookup point, texels; size : the map's texels.
    sun_facing : per part (by ``id`` of its GpuPart): whether its sun term is ``max(0, n·s)`` of
        the triangle's eye-facing normal (a flat diffuse part), so a side facing away needs no tap.
    """

    direction: tuple
    eye: tuple
    texture_matrix: bytes
    reach_world: float
    reach_texels: float
    size: int
    sun_facing: frozenset


def sun_taps(parts, settings, sun_world, eye, projection, size: int) -> SunTaps:
    """The :class:`SunTaps` of a frame: the renderer's drawn ``parts`` (GpuPart), its
    ``RenderSettings``, the sun's world direction, the eye, the ``SunProjection`` and map size."""
    from relightviewer.render.shadows import shadow_bias

    facing = frozenset(id(gp) for gp in parts
                       if gp.flat and (settings.material_override or gp.part.material.type) == "diffuse")  # fmt: skip
    reach = sum(shadow_bias(settings.shadow_softness).normal_offset) * projection.texel_world
    return SunTaps(tuple(float(v) for v in sun_world), tuple(float(v) for v in eye),
                   np.asarray(projection.texture_matrix, np.float32).tobytes(), float(reach),
                   float(settings.shadow_softness), int(size), facing)  # fmt: skip


class FaceOrder:
    """Keeps each drawn part's index buffer ordered front faces first for the current eye (and,
    with a :class:`SunTaps`, the triangles needing the shadow tap first on each side)."""

    def __init__(self) -> None:
        # id(GpuPart) -> (part, [tri, normals, offsets, last groups, off-map key, off-map] | None)
        self._parts: dict[int, tuple] = {}
        self._draws: dict[int, list] = {}

    def apply(self, parts, eye, sun: SunTaps | None = None) -> None:
        """Reorder the index buffers of ``parts`` (:class:`~relightviewer.render.meshes.GpuPart`)
        for ``eye`` (world) and ``sun``; a buffer is rewritten only when its grouping changed."""
        eye = np.asarray(eye, dtype=np.float64)
        known, draws = {}, {}
        for gp in parts:
            entry = self._parts.get(id(gp))
            if entry is None or entry[0] is not gp:
                entry = (gp, _faces(gp))
            known[id(gp)] = entry
            faces = entry[1]
            if faces is None:
                continue
            tri, n, d, last = faces[:4]
            front = n @ eye > d
            group = np.where(front, 0, 2).astype(np.int8)  # 0/1 front with/without the tap, 2/3 back
            if sun is not None:
                group += ~_needs_tap(gp, faces, sun)
            if last is None or not np.array_equal(group, last):
                order = np.argsort(group, kind="stable")
                gp.ibo.write(tri[order].tobytes())
                faces[3] = group
            counts = np.bincount(group, minlength=4)
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            draws[id(gp)] = [(3 * int(a), 3 * int(c), g % 2 == 0) for g, (a, c) in enumerate(zip(starts, counts)) if c]
        self._parts = known  # parts no longer drawn are forgotten
        self._draws = draws

    def draws(self, gp, shadows: bool) -> list:
        """``[(first index, index count, with the shadow tap)]`` of ``gp``'s draw calls: one call
        of every triangle without shadows (or a part :meth:`apply` did not order), else a call per
        non-empty group (module docstring)."""
        ranges = self._draws.get(id(gp))
        if not shadows or ranges is None:
            return [(0, -1, shadows)]
        return ranges


def _needs_tap(gp, faces: list, sun: SunTaps) -> np.ndarray:
    """(T,) bool: the triangles of ``gp`` whose shadow tap can change their colour."""
    tri = faces[0]
    key = (sun.texture_matrix, sun.reach_world, sun.reach_texels, sun.size)
    if len(faces) < 6 or faces[4] != key:  # the footprint off the map, per sun (not per eye)
        pos = np.asarray(gp.mesh.positions, np.float64)
        m = np.frombuffer(sun.texture_matrix, np.float32).reshape(4, 4).astype(np.float64)
        # the lookup's offset, mapped (|row| per world unit), the filter's reach and a texel of slack
        margin = sun.reach_world * np.linalg.norm(m[:2, :3], axis=1).max() + (sun.reach_texels + 2.0) / sun.size
        st = pos @ m[:2, :3].T + m[:2, 3]  # (V, 2) map x, y (orthographic: no divide)
        corner = st[tri]  # (T, 3, 2)
        lo, hi = corner.min(axis=1), corner.max(axis=1)
        off = ((hi < -margin) | (lo > 1.0 + margin)).any(axis=1)
        faces[4:] = [key, off]
    need = ~faces[5]
    if id(gp) in sun.sun_facing:
        # the shader's v_sun_cos per vertex: max(0, n·s) of the vertex normal turned to the eye
        # (model.glsl, SH_PER_VERTEX); a triangle needs the tap if it is > 0 at a corner (with a
        # little slack at 0, where the GPU's rounding may differ)
        if len(faces) < 8:
            src = gp.mesh
            vn = np.asarray(src.normals, np.float64)
            vn = vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-30)
            faces[6:] = [vn, np.einsum("ij,ij->i", vn, np.asarray(src.positions, np.float64))]
        vn, vd = faces[6], faces[7]
        eps = 1e-6
        to_eye = vn @ np.asarray(sun.eye, np.float64) - vd
        ns = vn @ np.asarray(sun.direction, np.float64)
        lit = ((to_eye >= -eps) & (ns > -eps)) | ((to_eye < eps) & (ns < eps))
        need &= lit[tri].any(axis=1)
    return need


def _faces(gp) -> list | None:
    """``[triangles (T, 3) uint32, normals (T, 3), offsets (T,), None]`` of a part's index buffer
    and the positions it was uploaded from (``GpuPart.mesh``: the re-meshed ones with occlusion,
    the de-indexed originals of a share-atlas part), or ``None``
    above MAX_TRIANGLES."""
    tri = np.frombuffer(gp.ibo.read(), np.uint32).reshape(-1, 3)
    if len(tri) > MAX_TRIANGLES or len(tri) == 0:
        return None
    pos = np.asarray(gp.mesh.positions, np.float64)
    p0 = pos[tri[:, 0]]
    n = np.cross(pos[tri[:, 1]] - p0, pos[tri[:, 2]] - p0)
    return [tri.copy(), n, np.einsum("ij,ij->i", n, p0), None]
