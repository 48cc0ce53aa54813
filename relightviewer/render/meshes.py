"""A scene's meshes on the GPU (moderngl): one interleaved vertex buffer and index buffer per part.

Vertices are ``3f position, 3f normal, 2f uv`` — and, for a part drawn with its precomputed
occlusion (:mod:`relightviewer.lighting.occlusion`), the re-meshed part's vertices with their
visibility bits (``4u 4u``: 256 bits, one per world direction, unused words 0); one VAO per program.
A part is *flat-shaded* when each triangle's three vertex normals are equal (every part of the
default scene): its SH irradiance and shadow-map coordinates can then be evaluated per vertex
(``SH_PER_VERTEX`` in ``shaders/model.glsl``) with the per-pixel result.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from relightviewer.scene.model import Part

__all__ = ["GpuPart", "flat_shaded", "occlusion_uniforms", "upload_part", "with_occlusion"]

_LAYOUT = ("3f 3f 2f", "in_position", "in_normal", "in_uv")
_OCCLUSION_LAYOUT = ("3f 3f 2f 4u 4u", "in_position", "in_normal", "in_uv", "in_occ_vis0", "in_occ_vis1")
_OCCLUSION_WORDS = 8  # two uvec4: MAX_RAYS / 32


@dataclass
class GpuPart:
    part: Part
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    vaos: dict = field(default_factory=dict)
    bounds: tuple = ()  # (lo (3,), hi (3,)) of the uploaded positions
    flat: bool = False  # every triangle's three vertex normals are equal (SH_PER_VERTEX applies)
    occlusion: bool = False  # the vertices carry the visibility bits (the OCCLUSION variant)
    rays: int = 0  # world directions of those bits

    def vao(self, ctx: moderngl.Context, prog: moderngl.Program) -> moderngl.VertexArray:
        vao = self.vaos.get(id(prog))
        if vao is None:  # skip_errors: a variant may not read every attribute
            layout = _OCCLUSION_LAYOUT if self.occlusion else _LAYOUT
            vao = ctx.vertex_array(prog, [(self.vbo, *layout)], index_buffer=self.ibo, index_element_size=4,
                                   skip_errors=True)  # fmt: skip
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


def upload_part(ctx: moderngl.Context, part: Part, transfer=None) -> GpuPart:
    """A part's vertex and index buffers, its bounds and whether it is flat-shaded; with a
    :class:`~relightviewer.lighting.occlusion.PartTransfer` the re-meshed part and its
    visibility bits instead (``GpuPart.occlusion``)."""
    if transfer is None:
        data = np.concatenate([part.positions, part.normals, part.uvs], axis=1).astype(np.float32)
        indices = part.indices
        flat, bounds = flat_shaded(part), part.bounds()
    else:
        attrs = np.concatenate([transfer.positions, transfer.normals, transfer.uvs], axis=1).astype(np.float32)
        words = np.zeros((len(attrs), _OCCLUSION_WORDS), np.uint32)
        vis = np.asarray(transfer.visibility, np.uint32)
        words[:, :vis.shape[1]] = vis
        data = np.concatenate([attrs.view(np.uint32), words], axis=1)
        indices = transfer.indices
        tri = np.asarray(indices, np.int64).reshape(-1, 3)
        corners = np.asarray(transfer.normals, np.float32)[tri]
        flat = bool(tri.size) and bool(np.abs(corners - corners[:, :1]).max() <= 1e-6)
        pos = np.asarray(transfer.positions, np.float32)
        bounds = (pos.min(axis=0).astype(np.float64), pos.max(axis=0).astype(np.float64)) if len(pos) else part.bounds()
    vbo = ctx.buffer(np.ascontiguousarray(data).tobytes())
    ibo = ctx.buffer(np.ascontiguousarray(indices, dtype=np.uint32).tobytes())
    return GpuPart(part, vbo, ibo, bounds=bounds, flat=flat, occlusion=transfer is not None,
                   rays=0 if transfer is None else transfer.rays)  # fmt: skip


def with_occlusion(ctx: moderngl.Context, parts: list[GpuPart], occlusion, current: str | None):
    """``(parts, key)``: the parts uploaded again with their visibility bits from
    ``occlusion`` (a :class:`~relightviewer.lighting.occlusion.SceneOcclusion`; ``None`` or one
    of other meshes: without), the old buffers released; unchanged when ``key == current``."""
    if occlusion is not None:
        from relightviewer.lighting.occlusion import mesh_digest

        if occlusion.key != mesh_digest([gp.part for gp in parts]):
            occlusion = None
    key = occlusion.key if occlusion is not None else None
    if key == current:
        return parts, current
    transfers = occlusion.parts if occlusion is not None else {}
    new = [upload_part(ctx, gp.part, transfers.get(gp.part.name)) for gp in parts]
    for gp in parts:
        gp.release()
    return new, key


_RADIANCE: dict = {}


def occlusion_uniforms(lighting, env_rot: np.ndarray, rays: int) -> tuple[int, bytes, bytes]:
    """``(u_occ_rays, u_occ_dir, u_occ_radiance)`` of ``include/occlusion.glsl``: the world
    directions and the environment's mean radiance over each one's cell (a blend mixed as the
    GPU mixes it), rotated by ``u_env_rot``, as float32 bytes padded to ``MAX_RAYS``; kept for
    the last few lightings and rotations."""
    from relightviewer.lighting.occlusion import MAX_RAYS, ray_directions, ray_radiance

    envs = (lighting.environment, lighting.environment_b)
    key = (tuple(None if e is None else e.key for e in envs), float(lighting.weight), int(rays),
           np.asarray(env_rot, np.float64).tobytes())  # fmt: skip
    hit = _RADIANCE.get(key)
    if hit is None:
        radiance = ray_radiance(envs[0].cube, env_rot, rays)
        if envs[1] is not None:
            w = float(lighting.weight)
            radiance = (1.0 - w) * radiance + w * ray_radiance(envs[1].cube, env_rot, rays)
        dirs = np.zeros((2, MAX_RAYS, 3), np.float32)
        dirs[0, :rays], dirs[1, :rays] = ray_directions(rays), radiance
        hit = (int(rays), dirs[0].tobytes(), dirs[1].tobytes())
        if len(_RADIANCE) >= 8:
            _RADIANCE.pop(next(iter(_RADIANCE)))
        _RADIANCE[key] = hit
    return hit
