"""A scene's meshes on the GPU (moderngl): one interleaved vertex buffer and index buffer per part.

Vertices are ``3f position, 3f normal, 2f uv``; one VAO per program the part is drawn with.
A part is *flat-shaded* when each triangle's three vertex normals are equal (every part of the
default scene): its SH irradiance and shadow-map coordinates can then be evaluated per vertex
(``SH_PER_VERTEX`` in ``shaders/model.glsl``) with the per-pixel result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from relightviewer.scene.model import Part

__all__ = ["GpuPart", "flat_shaded", "upload_part"]


@dataclass
class GpuPart:
    part: Part
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    vaos: dict = field(default_factory=dict)
    bounds: tuple = ()  # (lo (3,), hi (3,)) of the uploaded positions
    flat: bool = False  # every triangle's three vertex normals are equal (SH_PER_VERTEX applies)

    def vao(self, ctx: moderngl.Context, prog: moderngl.Program) -> moderngl.VertexArray:
        vao = self.vaos.get(id(prog))
        if vao is None:  # skip_errors: a variant may not read every attribute
            vao = ctx.vertex_array(prog, [(self.vbo, "3f 3f 2f", "in_position", "in_normal", "in_uv")],
                                   index_buffer=self.ibo, index_element_size=4, skip_errors=True)  # fmt: skip
            self.vaos[id(prog)] = vao
        return vao

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.vbo.release()
        self.ibo.release()


def flat_shaded(part: Part, tol: float = 1e-6) -> bool:
    """Whether every triangle of a part has three equal vertex normals (within ``tol``)."""
    normals = np.asarray(part.normals, dtype=np.float32)
    tri = np.asarray(part.indices, dtype=np.int64).reshape(-1, 3)
    if tri.size == 0:
        return False
    corners = normals[tri]  # (T, 3, 3)
    return bool(np.abs(corners - corners[:, :1]).max() <= tol)


def upload_part(ctx: moderngl.Context, part: Part) -> GpuPart:
    """A part's vertex and index buffers, its bounds and whether it is flat-shaded."""
    data = np.concatenate([part.positions, part.normals, part.uvs], axis=1).astype(np.float32)
    vbo = ctx.buffer(np.ascontiguousarray(data).tobytes())
    ibo = ctx.buffer(np.ascontiguousarray(part.indices, dtype=np.uint32).tobytes())
    return GpuPart(part, vbo, ibo, bounds=part.bounds(), flat=flat_shaded(part))
