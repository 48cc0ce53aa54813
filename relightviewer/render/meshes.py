"""A scene's meshes on the GPU (moderngl): one interleaved vertex buffer and index buffer per part.

Vertices are ``3f position, 3f normal, 2f uv`` — and, for a part drawn with its precomputed
occlusion (:mod:`relightviewer.lighting.occlusion`), the re-meshed part's vertices, and a second
buffer ``3f 3f`` of each vertex's open share of the environment's diffuse light for its front and
back side, computed from its visibility bits on the CPU when the lighting or its rotation changes
(:meth:`GpuPart.update_occlusion`: a few ms, never per camera move); one VAO per program.
A part is *flat-shaded* when each triangle's three vertex normals are equal (every part of the
default scene): its SH irradiance and shadow-map coordinates can then be evaluated per vertex
(``SH_PER_VERTEX`` in ``shaders/model.glsl``) with the per-pixel result.  A flat part that the
occlusion re-meshed finer is drawn with its own triangles instead, de-indexed with ``2f`` atlas
uvs, and reads the re-meshed part's shares from a texture (:mod:`relightviewer.render.share_atlas`,
``OCCLUSION_ATLAS``; ``GpuPart.atlas``): the shares are the same, the triangles drawn fewer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moderngl
import numpy as np

from relightviewer.scene.model import Part

__all__ = ["GpuPart", "flat_shaded", "upload_part", "with_occlusion"]

_LAYOUT = ("3f 3f 2f", "in_position", "in_normal", "in_uv")
_SHARE_LAYOUT = ("3f 3f", "in_occ_front", "in_occ_back")
_ATLAS_LAYOUT = ("3f 3f 2f 2f", "in_position", "in_normal", "in_uv", "in_atlas_uv")


@dataclass
class GpuPart:
    part: Part
    vbo: moderngl.Buffer
    ibo: moderngl.Buffer
    vaos: dict = field(default_factory=dict)
    bounds: tuple = ()  # (lo (3,), hi (3,)) of the uploaded positions
    flat: bool = False  # every triangle's three vertex normals are equal (SH_PER_VERTEX applies)
    transfer: object = None  # the PartTransfer drawn (OCCLUSION variant), else None
    share_vbo: moderngl.Buffer | None = None  # (V, 2, 3) float32 open shares, front and back
    share_key: tuple = ()  # the lighting they were computed for
    shares: object = None  # the OpenShares solver, made on the first update
    share_cache: dict = field(default_factory=dict)  # lighting key -> share bytes, oldest first
    atlas: object = None  # the ShareAtlas the shares are read from (the part drawn coarse), else None

    @property
    def occlusion(self) -> bool | str:
        """The part is drawn with the precomputed occlusion (the OCCLUSION variant applies):
        ``"atlas"`` where its shares come from its share atlas (``OCCLUSION_ATLAS``), else ``True``."""
        return "atlas" if self.atlas is not None else self.transfer is not None

    @property
    def mesh(self):
        """What the vertex buffer holds (``positions``, ``normals``): the de-indexed original
        triangles of an atlas part, the re-meshed part of an occluded one, else the part."""
        if self.atlas is not None:
            return self.atlas.coarse
        return self.transfer if self.transfer is not None else self.part

    def vao(self, ctx: moderngl.Context, prog: moderngl.Program) -> moderngl.VertexArray:
        vao = self.vaos.get(id(prog))
        if vao is None:  # skip_errors: a variant may not read every attribute
            content = [(self.vbo, *(_LAYOUT if self.atlas is None else _ATLAS_LAYOUT))]
            if self.share_vbo is not None:
                content.append((self.share_vbo, *_SHARE_LAYOUT))
            vao = ctx.vertex_array(prog, content, index_buffer=self.ibo, index_element_size=4, skip_errors=True)
            self.vaos[id(prog)] = vao
        return vao

    def update_occlusion(self, lighting, env_rot: np.ndarray) -> bool:
        """The open shares for ``lighting`` (a FrameLighting) rotated by ``u_env_rot``, written to
        the share buffer when they changed (``True``): the environment (the sun-free remainder
        where the sun is split off; a blend mixed as the GPU mixes it) averaged over the world
        directions' cells, weighted by each vertex's visibility bits and its cosine."""
        if self.transfer is None:
            return False
        radiance, key = _ray_radiance(lighting, env_rot, self.transfer.rays, self.transfer.levels)
        if key == self.share_key:
            return False
        if self.shares is None:
            from relightviewer.lighting.occlusion import OpenShares

            self.shares = OpenShares(self.transfer)
        data = self.share_cache.pop(key, None)
        if data is None:  # kept for the last few lightings: switching back costs an upload only
            data = self.shares(radiance).tobytes()
        self.share_cache[key] = data
        while len(self.share_cache) > 4:
            self.share_cache.pop(next(iter(self.share_cache)))
        if self.atlas is not None:
            self.atlas.update(np.frombuffer(data, np.float32))
        else:
            self.share_vbo.write(data)
        self.share_key = key
        return True

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        self.vbo.release()
        if self.share_vbo is not None:
            self.share_vbo.release()
        if self.atlas is not None:
            self.atlas.release()
        self.ibo.release()


def flat_shaded(part: Part, tol: float = 1e-6) -> bool:
    """Whether every triangle of a part has three equal vertex normals (within ``tol``)."""
    normals = np.asarray(part.normals, dtype=np.float32)
    tri = np.asarray(part.indices, dtype=np.int64).reshape(-1, 3)
    if tri.size == 0:
        return False
    corners = normals[tri]  # (T, 3, 3)
    return bool(np.abs(corners - corners[:, :1]).max() <= tol)


def upload_part(ctx: moderngl.Context, part: Part, transfer=None, shares=None, texel: float | None = None) -> GpuPart:
    """A part's vertex and index buffers, its bounds and whether it is flat-shaded; with a
    :class:`~relightviewer.lighting.occlusion.PartTransfer` the re-meshed part and its
    visibility bits instead (``GpuPart.occlusion``), and its
    :class:`~relightviewer.lighting.occlusion.OpenShares` where already built (else made on the
    first lighting).  A flat part re-meshed finer gets a share atlas of ``texel`` world units a
    texel (:func:`~relightviewer.render.share_atlas.texel_size`; default: of its own bounds) and
    is drawn with its own triangles (:func:`~relightviewer.render.share_atlas.atlas_wanted`)."""
    from relightviewer.render import share_atlas

    if texel is None:
        lo, hi = part.bounds()
        texel = share_atlas.texel_size(float(np.linalg.norm(np.subtract(hi, lo))) or 1.0, part.name)
    atlas = None
    if transfer is not None and share_atlas.atlas_wanted(part, transfer, flat_shaded(part), texel):
        try:
            atlas = share_atlas.ShareAtlas(ctx, part, transfer, texel)
        except ValueError:  # beyond the atlas's limits (share_atlas: vertices, texture sides): per-vertex shares
            atlas = None
    if atlas is not None:
        vbo = ctx.buffer(np.ascontiguousarray(atlas.vertex_data).tobytes())
        ibo = ctx.buffer(np.arange(len(atlas.vertex_data), dtype=np.uint32).tobytes())
        return GpuPart(part, vbo, ibo, bounds=part.bounds(), flat=True, transfer=transfer,
                       shares=shares, atlas=atlas)  # fmt: skip
    if transfer is None:
        data = np.concatenate([part.positions, part.normals, part.uvs], axis=1).astype(np.float32)
        indices = part.indices
        flat, bounds = flat_shaded(part), part.bounds()
    else:
        data = np.concatenate([transfer.positions, transfer.normals, transfer.uvs], axis=1).astype(np.float32)
        indices = transfer.indices
        tri = np.asarray(indices, np.int64).reshape(-1, 3)
        corners = np.asarray(transfer.normals, np.float32)[tri]
        flat = bool(tri.size) and bool(np.abs(corners - corners[:, :1]).max() <= 1e-6)
        pos = np.asarray(transfer.positions, np.float32)
        bounds = (pos.min(axis=0).astype(np.float64), pos.max(axis=0).astype(np.float64)) if len(pos) else part.bounds()
    vbo = ctx.buffer(np.ascontiguousarray(data).tobytes())
    ibo = ctx.buffer(np.ascontiguousarray(indices, dtype=np.uint32).tobytes())
    share_vbo = None if transfer is None else ctx.buffer(np.ones((len(data), 6), np.float32).tobytes(), dynamic=True)
    return GpuPart(part, vbo, ibo, bounds=bounds, flat=flat, transfer=transfer, share_vbo=share_vbo,
                   shares=shares if transfer is not None else None)  # fmt: skip


def with_occlusion(ctx: moderngl.Context, parts: list[GpuPart], occlusion, current: str | None):
    """``(parts, key)``: the parts uploaded again with their visibility bits from
    ``occlusion`` (a :class:`~relightviewer.lighting.occlusion.SceneOcclusion`; ``None`` or one
    of other meshes: without), the old buffers released; unchanged when ``key == current``.
    ``key`` is the mesh digest, with ``-L<levels>`` for a refined occlusion (the viewer swaps
    the refined one in for the coarse one of the same meshes)."""
    if occlusion is not None:
        from relightviewer.lighting.occlusion import mesh_digest

        if occlusion.key != mesh_digest([gp.part for gp in parts]):
            occlusion = None
    key = None if occlusion is None else occlusion.key + (f"-L{occlusion.levels}" if occlusion.levels else "")
    if key == current:
        return parts, current
    transfers = occlusion.parts if occlusion is not None else {}
    shares = occlusion.shares if occlusion is not None else {}
    from relightviewer.lighting.occlusion import model_bounds
    from relightviewer.render.share_atlas import texel_size

    lo, hi = model_bounds([gp.part for gp in parts])  # the diagonal the re-mesh's edges are fractions of
    diag = float(np.linalg.norm(hi - lo)) or 1.0

    new = [upload_part(ctx, gp.part, transfers.get(gp.part.name), shares.get(gp.part.name),
                       texel_size(diag, gp.part.name)) for gp in parts]  # fmt: skip
    for gp in parts:
        gp.release()
    return new, key


_RADIANCE: dict = {}


def _ray_radiance(lighting, env_rot: np.ndarray, rays: int, levels: int) -> tuple[np.ndarray, tuple]:
    """``(L_j (rays · 4^levels, 3), key)``: the lighting's environment averaged over each finest
    world direction's cell (:func:`~relightviewer.lighting.occlusion.ray_radiance`), rotated by
    ``u_env_rot``, a blend mixed as the GPU mixes it; kept for the last few lightings and rotations."""
    from relightviewer.lighting.occlusion import ray_radiance

    envs = (lighting.environment, lighting.environment_b)
    key = (tuple(None if e is None else e.key for e in envs), float(lighting.weight), int(rays), int(levels),
           np.asarray(env_rot, np.float64).tobytes())  # fmt: skip
    radiance = _RADIANCE.get(key)
    if radiance is None:
        radiance = ray_radiance(envs[0].cube, env_rot, rays, levels)
        if envs[1] is not None:
            w = float(lighting.weight)
            radiance = (1.0 - w) * radiance + w * ray_radiance(envs[1].cube, env_rot, rays, levels)
        if len(_RADIANCE) >= 8:
            _RADIANCE.pop(next(iter(_RADIANCE)))
        _RADIANCE[key] = radiance
    return radiance, key
