"""Draw order of a part's triangles: front faces first, back faces after (numpy; moderngl buffers).

With the depth test a closed shell's far side is then rejected before it is shaded, instead of
shaded and overdrawn by the near side drawn after it: on llvmpipe the default building's frame
at 1920×1080 took ~10 % fewer instructions (benchmarks/render.md, 2026-12-21).  Each triangle
is still drawn once, front faces in their own order, so the frame is the same but where a front
and a back face tie in depth (the one drawn first wins).  Nothing is culled: a surface seen from
behind (two-sided shading) is drawn as before.

A triangle is a front face when the eye is on the side its counter-clockwise winding faces,
``((p1 − p0) × (p2 − p0)) · (eye − p0) > 0`` — GL's own front face for a perspective view.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FaceOrder", "MAX_TRIANGLES"]

#: Parts with more triangles keep their order (the per-frame test and upload would cost more
#: than the overdraw they save).
MAX_TRIANGLES = 200_000


class FaceOrder:
    """Keeps each drawn part's index buffer ordered front faces first for the current eye."""

    def __init__(self) -> None:
        self._parts: dict[int, tuple] = {}  # id(GpuPart) -> (part, [tri, normals, offsets, last split] | None)

    def apply(self, parts, eye) -> None:
        """Reorder the index buffers of ``parts`` (:class:`~relightviewer.render.meshes.GpuPart`)
        for ``eye`` (world); a buffer is rewritten only when its front/back split changed."""
        eye = np.asarray(eye, dtype=np.float64)
        known = {}
        for gp in parts:
            entry = self._parts.get(id(gp))
            if entry is None or entry[0] is not gp:
                entry = (gp, _faces(gp))
            known[id(gp)] = entry
            faces = entry[1]
            if faces is None:
                continue
            tri, n, d, last = faces
            front = n @ eye > d
            if last is None or not np.array_equal(front, last):
                gp.ibo.write(np.concatenate([tri[front], tri[~front]]).tobytes())
                faces[3] = front
        self._parts = known  # parts no longer drawn are forgotten


def _faces(gp) -> list | None:
    """``[triangles (T, 3) uint32, normals (T, 3), offsets (T,), None]`` of a part's index buffer
    and the positions it was uploaded from (the re-meshed ones with occlusion), or ``None``
    above MAX_TRIANGLES."""
    tri = np.frombuffer(gp.ibo.read(), np.uint32).reshape(-1, 3)
    if len(tri) > MAX_TRIANGLES or len(tri) == 0:
        return None
    pos = np.asarray((gp.transfer if gp.transfer is not None else gp.part).positions, np.float64)
    p0 = pos[tri[:, 0]]
    n = np.cross(pos[tri[:, 1]] - p0, pos[tri[:, 2]] - p0)
    return [tri.copy(), n, np.einsum("ij,ij->i", n, p0), None]
