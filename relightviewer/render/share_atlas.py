"""Open shares in a texture (a share atlas): a flat occluded part drawn with its own coarse triangles.

The occlusion's re-mesh (:func:`relightviewer.lighting.occlusion.compute_occlusion`) splits a
part's triangles so that the per-vertex open shares can follow the eave's shadow (the default
building's walls 3 068 → 8 818 triangles).  On llvmpipe every drawn triangle costs ~9.5 k
instructions whatever its size (the 4×4 blocks on its edges are shaded once per triangle), so
the re-mesh is paid on every frame although it only carries a field that changes with the lighting.
Here the fine mesh's shares are rendered into a texture once per lighting change and the part is
drawn with its original triangles, which read the share there (``OCCLUSION_ATLAS`` in
``shaders/model.glsl``: one bilinear fetch per pixel).

Layout (:func:`plan_atlas`, GL-free): one rectangle per **original** triangle, in the triangle's
own plane basis (its longest edge along x; a sliver stretched across to :data:`MIN_TEXELS`),
:data:`PAD` texels of padding around it, shelf-packed into one atlas of ``W × H`` texels; the
texture is ``W × 2H`` RGBA8: the front sides' shares in rows ``[0, H)``, the back sides' in
``[H, 2H)`` (the vertex shader adds ``0.5`` to ``v`` where the eye sees the back, as
``open_share`` picks a side today).  Texel sizes (:func:`part_texels`): the re-mesh's finest
edge over :data:`TEXELS_PER_EDGE` where it split a triangle that far, its own finest edge over
that where less, a quarter of its longest edge where not at all (the share is linear there).
The original mesh is de-indexed, each corner with its triangle's atlas ``uv`` (the parts' own
uvs repeat).  Every re-meshed triangle lies inside one original triangle (midpoint splits):
:func:`parent_triangles` finds it, so its corners get that rectangle's coordinates.

Once per part a **map** is drawn from the re-meshed triangles (``shaders/share_atlas_map.glsl``,
RGBA32UI): for each texel the three re-meshed vertices and the weights whose sum is its share —
the barycentric coordinates of a texel centre inside a triangle, and for the padding (the
texels up to :data:`GROW` outside the original triangle that the frame's bilinear reads reach)
the nearest re-meshed triangle's, extrapolated linearly (a sliver's: its nearest point's).  On a
lighting change (where ``GpuPart.update_occlusion`` wrote the share buffer before) the per-vertex
shares are uploaded as a texture and one full-screen pass per half sums them into the atlas
(``shaders/share_atlas.glsl``; a half with one share everywhere, a closed building's inside, is
cleared to it).  Inside a triangle the texels are the per-vertex path's values (to 8 bits); the
frame reads their bilinear interpolation: the piecewise-linear field up to its kinks at the
re-mesh's edges (benchmarks/render.md figures: HDR within 0.4 % at the 99th percentile).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

__all__ = ["ATLAS_ENABLED", "AtlasPlan", "AtlasSoup", "GROW", "MASK_EMPTY_TEXELS", "MIN_DENSITY", "PAD", "SHARE_ROW",
           "ShareAtlas",
           "TEXELS_PER_EDGE",
           "atlas_wanted", "parent_triangles", "part_texels", "plan_atlas", "shelf_pack", "texel_size"]  # fmt: skip

#: Draw flat occluded parts coarse with their shares from an atlas (``RELIGHTVIEWER_SHARE_ATLAS=0``: the
#: per-vertex shares of the re-meshed part, for A/B comparisons).
ATLAS_ENABLED = os.environ.get("RELIGHTVIEWER_SHARE_ATLAS", "1") != "0"
#: The lighting change's pass only over the texels the map fills (a depth mask drawn once: half of
#: the default building's atlas texels are empty -- the rest of each rectangle, the packing's gaps).
MASK_EMPTY_TEXELS = True
#: Extra triangles per square of the re-mesh's finest edge below which a part keeps its re-mesh:
#: the atlas's fetch per pixel then costs about what the triangles it saves do (default building
#: at 1080p: the ground, 0.37, -0.2 M instructions a frame for a sixth of the atlas update; the
#: end windows, 0.43, -0.4 M; the windows, 0.72, -3.1 M; the walls, 2.9, -35 M).
MIN_DENSITY = 0.4
#: Texels per the re-mesh's finest edge (``MIN_EDGE_FRACTION`` of the diagonal, 3× on the ground).
TEXELS_PER_EDGE = 8.0
#: Texels of padding around each rectangle (a bilinear read reaches up to one texel out) ...
PAD = 2
#: ... filled by each re-meshed triangle grown by this many texels, its share extrapolated ...
GROW = 1.5
#: ... with no barycentric coordinate below this (a sliver's extrapolation stays bounded).
EXTRAPOLATE = -0.75
#: A triangle narrower than this many texels is stretched across to it (at most MAX_STRETCH times):
#: a window frame's sliver gets texels of its own instead of its rectangle's padding.
MIN_TEXELS = 3.0
MAX_STRETCH = 64.0
#: Atlas size limits: texels per side (both halves) and in all (RGBA32F: 16 bytes a texel).
ATLAS_DTYPE = "f1"
MAX_SIDE = 8192
MAX_TEXELS = 1 << 23


def texel_size(diag: float, name: str) -> float:
    """World size of a texel of part ``name`` in a model of non-ground diagonal ``diag``: the
    re-mesh's finest edge (:data:`~relightviewer.lighting.occlusion.MIN_EDGE_FRACTION` of it,
    three times on the ground) over :data:`TEXELS_PER_EDGE`."""
    from relightviewer.lighting.occlusion import MIN_EDGE_FRACTION

    return float(diag) * MIN_EDGE_FRACTION * (3.0 if name == "ground" else 1.0) / TEXELS_PER_EDGE


def atlas_wanted(part, transfer, flat: bool, texel: float) -> bool:
    """Whether a part is drawn with its own triangles from an atlas of ``texel`` world units a
    texel: flat-shaded, and re-meshed into at least :data:`MIN_DENSITY` more triangles per
    square of the re-mesh's finest edge (``texel × TEXELS_PER_EDGE``) of its area."""
    coarse, fine = len(part.indices), len(transfer.indices)
    if not (ATLAS_ENABLED and flat and 0 < coarse < fine):
        return False
    p = np.asarray(part.positions, np.float64)[np.asarray(part.indices, np.int64).reshape(-1, 3)]
    area = 0.5 * float(np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())
    return (fine - coarse) * (texel * TEXELS_PER_EDGE) ** 2 >= MIN_DENSITY * area


def shelf_pack(sizes: np.ndarray, width: int) -> tuple[np.ndarray, int]:
    """``(origins (N, 2) int64, height)``: rectangles ``sizes`` (N, 2) (w, h) placed on shelves of
    ``width`` texels, tallest first; no two overlap, each lies inside ``width × height``."""
    sizes = np.asarray(sizes, np.int64).reshape(-1, 2)
    if len(sizes) and sizes[:, 0].max() > width:
        raise ValueError(f"a rectangle {int(sizes[:, 0].max())} texels wide does not fit a {width}-texel shelf")
    order = np.lexsort((-sizes[:, 0], -sizes[:, 1]))
    origins = np.zeros((len(sizes), 2), np.int64)
    x = y = shelf = 0
    for i in order.tolist():
        w, h = int(sizes[i, 0]), int(sizes[i, 1])
        if x + w > width:
            x, y, shelf = 0, y + shelf, 0
        origins[i] = (x, y)
        x += w
        shelf = max(shelf, h)
    return origins, y + shelf


def _charts(pos: np.ndarray, tri: np.ndarray, texel: float):
    """Per triangle its plane map: ``(anchor (T, 3), basis (T, 3, 2) in texels per world unit,
    lowest xy (T, 2), corner xy (T, 3, 2) from PAD, rectangle sizes (T, 2))``: the longest edge along x."""
    p = pos[tri]  # (T, 3, 3)
    edges = np.roll(p, -1, axis=1) - p  # edge k: corner k -> k+1
    k = np.argmax(np.linalg.norm(edges, axis=2), axis=1)
    t = np.arange(len(tri))
    a = p[t, k]
    e1 = edges[t, k]
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-30)
    nrm = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    e2 = np.cross(nrm, e1)
    length = np.linalg.norm(e2, axis=1, keepdims=True)
    other = np.cross(e1, np.where(np.abs(e1[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
    e2 = np.where(length > 1e-30, e2 / np.maximum(length, 1e-30), other / np.linalg.norm(other, axis=1, keepdims=True))
    basis = np.stack([e1, e2], axis=2) / np.broadcast_to(np.asarray(texel, np.float64), len(tri))[:, None, None]
    xy = np.einsum("tcj,tjk->tck", p - a[:, None], basis)
    extent = xy.max(axis=1) - xy.min(axis=1)  # a sliver is stretched across to MIN_TEXELS
    stretch = np.where(extent > 1e-9, np.clip(MIN_TEXELS / np.maximum(extent, 1e-9), 1.0, MAX_STRETCH), 1.0)
    basis = basis * stretch[:, None, :]
    xy = xy * stretch[:, None, :]
    lo = xy.min(axis=1)
    xy = xy - lo[:, None] + PAD
    sizes = np.ceil(xy.max(axis=1) + PAD).astype(np.int64)
    return a, basis, lo, xy, sizes


@dataclass
class AtlasPlan:
    """Where each original triangle's rectangle lies and how world points map into it.

    size : (W, H) texels of one side's half (the texture is W × 2H).
    rects : (T, 4) int64, x0, y0, x1, y1 of original triangle t's rectangle (padding included).
    anchor : (T, 3), basis : (T, 3, 2), shift : (T, 2): texel xy of a world point p in triangle
        t's plane: ``(p − anchor[t]) @ basis[t] + shift[t]``.
    corner_xy : (T, 3, 2) float64, the original corners' texel coordinates (front half) ...
    corner_uv : (T, 3, 2) float32, ... and atlas uv (the de-indexed corners' ``in_atlas_uv``).
    """

    size: tuple
    rects: np.ndarray
    anchor: np.ndarray
    basis: np.ndarray
    shift: np.ndarray
    corner_xy: np.ndarray
    corner_uv: np.ndarray

    def texel_xy(self, points: np.ndarray, parent: np.ndarray) -> np.ndarray:
        """(N, 2) float64: atlas texel coordinates (front half) of world ``points`` (N, 3) in
        original triangles ``parent`` (N,)."""
        p = np.asarray(points, np.float64) - self.anchor[parent]
        return np.einsum("nj,njk->nk", p, self.basis[parent]) + self.shift[parent]


def plan_atlas(positions: np.ndarray, indices: np.ndarray, texel) -> AtlasPlan:
    """The atlas layout of a part's original triangles (module docstring) at ``texel`` world
    units a texel (one for all, or (T,) one per triangle), coarsened where it would exceed
    :data:`MAX_SIDE` or :data:`MAX_TEXELS`."""
    pos = np.asarray(positions, np.float64)
    tri = np.asarray(indices, np.int64).reshape(-1, 3)
    texel = np.asarray(texel, np.float64)
    if not (texel.size and np.all(texel > 0) and np.all(np.isfinite(texel))):
        raise ValueError(f"texel must be a positive length, got {texel}")
    for _ in range(32):
        anchor, basis, lo, xy, sizes = _charts(pos, tri, texel)
        total = int((sizes[:, 0] * sizes[:, 1]).sum())
        width = max(int(sizes[:, 0].max()), int(math.ceil(math.sqrt(total * 1.05))))
        if width <= MAX_SIDE and total <= MAX_TEXELS:
            origins, height = shelf_pack(sizes, width)
            if 2 * height <= MAX_SIDE and width * 2 * height <= 2 * MAX_TEXELS:
                break
        texel *= 1.5
    else:
        raise ValueError("the part's triangles do not fit a share atlas")
    shift = origins.astype(np.float64) + PAD - lo
    rects = np.concatenate([origins, origins + sizes], axis=1)
    texels = xy + origins[:, None].astype(np.float64)
    corner_uv = (texels / [width, 2 * height]).astype(np.float32)
    return AtlasPlan((width, height), rects, anchor, basis, shift, texels, corner_uv)


def part_texels(coarse_pos, coarse_tri, fine_pos, fine_tri, parent, texel: float) -> np.ndarray:
    """(T,) world size of each original triangle's texels: ``texel`` (the re-mesh's finest edge
    over :data:`TEXELS_PER_EDGE`) where the re-mesh split it down to that edge; its finest
    re-meshed edge over TEXELS_PER_EDGE where it was split less; a quarter of its longest edge
    where it was not split at all (the share is linear on it, the bilinear read exact at any size)."""
    cp = np.asarray(coarse_pos, np.float64)[np.asarray(coarse_tri, np.int64).reshape(-1, 3)]
    fp = np.asarray(fine_pos, np.float64)[np.asarray(fine_tri, np.int64).reshape(-1, 3)]
    count = np.bincount(parent, minlength=len(cp))
    finest = np.full(len(cp), np.inf)
    np.minimum.at(finest, parent, np.linalg.norm(fp - np.roll(fp, -1, axis=1), axis=2).min(axis=1))
    longest = np.linalg.norm(cp - np.roll(cp, -1, axis=1), axis=2).max(axis=1)
    size = np.where(count <= 1, longest / 4.0, finest / TEXELS_PER_EDGE)
    return np.maximum(np.where(np.isfinite(size) & (size > 0), size, texel), texel)


def parent_triangles(coarse_pos, coarse_tri, fine_pos, fine_tri, tol: float | None = None) -> np.ndarray:
    """(F,) int64: for each re-meshed triangle the original triangle that contains it (its
    centroid within ``tol`` of the original's plane and inside it), ``-1`` where none does (a
    degenerate triangle).  Candidates are the originals with the nearest centroids (a KD-tree),
    8 of them, then 64, 512, ... for the triangles left."""
    from scipy.spatial import cKDTree

    cp = np.asarray(coarse_pos, np.float64)
    ct = np.asarray(coarse_tri, np.int64).reshape(-1, 3)
    fp = np.asarray(fine_pos, np.float64)
    ft = np.asarray(fine_tri, np.int64).reshape(-1, 3)
    a, b, c = cp[ct[:, 0]], cp[ct[:, 1]], cp[ct[:, 2]]
    n = np.cross(b - a, c - a)
    area2 = np.einsum("ij,ij->i", n, n)
    if tol is None:
        tol = 1e-5 * float(np.linalg.norm(cp.max(axis=0) - cp.min(axis=0)) or 1.0)
    q = fp[ft].mean(axis=1)
    parent = np.full(len(ft), -1, np.int64)

    def test(fi: np.ndarray, cand: np.ndarray) -> np.ndarray:  # (N,), (N,) -> inside (N,)
        p, aa, nn, ar = q[fi], a[cand], n[cand], area2[cand]
        ok = ar > 0
        dist = np.abs(np.einsum("ij,ij->i", p - aa, nn)) / np.sqrt(np.maximum(ar, 1e-300))
        ok &= dist <= tol
        w = [np.einsum("ij,ij->i", np.cross(v1 - p, v2 - p), nn) / np.maximum(ar, 1e-300)
             for v1, v2 in ((b[cand], c[cand]), (c[cand], aa), (aa, b[cand]))]  # fmt: skip
        return ok & (np.min(w, axis=0) >= -1e-6)

    tree = cKDTree(cp[ct].mean(axis=1))
    left, done = np.arange(len(ft)), 0
    while len(left) and done < len(ct):  # the nearest 8 centroids, then 64, 512, ... for those left
        k = min(len(ct), max(8, 8 * done))
        near = tree.query(q[left], k=k)[1].reshape(len(left), k)
        for j in range(done, k):
            inside = test(left, near[:, j])
            parent[left[inside]] = near[inside, j]
            near, left = near[~inside], left[~inside]
        done = k
    return parent


class AtlasSoup:
    """The re-meshed triangles of one part in its atlas (GL-free): the instances of
    ``shaders/share_atlas_map.glsl``, rows of 14 float32: ``in_p0 in_p1 in_p2`` a triangle's
    corners (texels, front half), ``in_grow`` how far it maps the padding (:data:`GROW` for a
    re-meshed triangle with an edge on its original's boundary, else 0), ``in_rect`` the
    rectangle it stays in, ``in_v`` its corners' vertex numbers in the re-meshed part."""

    def __init__(self, plan: AtlasPlan, fine_xy: np.ndarray, fine_tri: np.ndarray, parent: np.ndarray) -> None:
        # the re-meshed triangles with an edge on their original's boundary (both ends on one of its edge lines)
        pc = plan.corner_xy[parent]  # (F, 3, 2)
        on = np.zeros((len(fine_xy), 3, 3), bool)  # [triangle, fine corner, parent edge]
        for j in range(3):
            a, b = pc[:, (j + 1) % 3], pc[:, (j + 2) % 3]
            e = b - a
            length = np.maximum(np.hypot(e[:, 0], e[:, 1]), 1e-30)
            rel = fine_xy - a[:, None]
            on[:, :, j] = np.abs(e[:, None, 0] * rel[..., 1] - e[:, None, 1] * rel[..., 0]) / length[:, None] < 1e-3
        self.edge = (on & np.roll(on, -1, axis=1)).any(axis=(1, 2))
        self.rows = np.concatenate([fine_xy.reshape(-1, 6), np.where(self.edge, GROW, 0.0)[:, None], plan.rects[parent],
                                    fine_tri], axis=1).astype(np.float32)  # fmt: skip


#: Width of the per-vertex share texture (texel ``2 v + side``; ``shaders/share_atlas.glsl``).
SHARE_ROW = 1024


class ShareAtlas:
    """A part's share atlas on the GPU (module docstring): the RGBA8 texture (front half, back
    half), its map (RGBA32UI, drawn once: :class:`AtlasSoup`) and the per-vertex share texture
    the full-screen pass of :meth:`update` reads on each lighting change.

    coarse : the drawn mesh (``positions``, ``normals`` (3T, 3) de-indexed originals); ``vertex_data``
    (3T, 10) float32: position, normal, uv, atlas uv.
    """

    def __init__(self, ctx, part, transfer, texel: float) -> None:
        import moderngl

        from relightviewer.render.shaders import program_sources

        self.ctx = ctx
        ct = np.asarray(part.indices, np.int64).reshape(-1, 3)
        ft = np.asarray(transfer.indices, np.int64).reshape(-1, 3)
        if len(transfer.positions) * 2 > SHARE_ROW * MAX_SIDE or len(transfer.positions) >= 1 << 24:
            raise ValueError("the re-meshed part has too many vertices for a share atlas")
        parent = parent_triangles(part.positions, ct, transfer.positions, ft)
        keep = parent >= 0  # a degenerate re-meshed triangle covers no texel
        self.plan = plan = plan_atlas(part.positions, ct, part_texels(part.positions, ct, transfer.positions,
                                                                      ft[keep], parent[keep], texel))  # fmt: skip
        fine_xy = plan.texel_xy(np.asarray(transfer.positions, np.float64)[ft[keep]].reshape(-1, 3),
                                np.repeat(parent[keep], 3)).reshape(-1, 3, 2)  # fmt: skip
        self.soup = AtlasSoup(plan, fine_xy, ft[keep], parent[keep])
        flat = ct.reshape(-1)
        pos = np.asarray(part.positions, np.float32)[flat]
        nrm = np.asarray(part.normals, np.float32)[flat]
        self.coarse = _Mesh(pos, nrm)
        self.vertex_data = np.concatenate([pos, nrm, np.asarray(part.uvs, np.float32)[flat],
                                           plan.corner_uv.reshape(-1, 2)], axis=1).astype(np.float32)  # fmt: skip
        w, h = plan.size
        self.texture = ctx.texture((w, 2 * h), 4, dtype=ATLAS_DTYPE)
        self.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.texture.repeat_x = self.texture.repeat_y = False
        self.depth = ctx.depth_renderbuffer((w, 2 * h))  # 0 where the map fills a texel (_draw_mask)
        self.fbo = ctx.framebuffer(color_attachments=[self.texture], depth_attachment=self.depth)
        self.shares = ctx.texture((SHARE_ROW, -(-2 * len(transfer.positions) // SHARE_ROW)), 4, dtype="f4")
        self.shares.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.map = ctx.texture((w, h), 4, dtype="u4")
        self.map.filter = (moderngl.NEAREST, moderngl.NEAREST)
        vs, fs, _ = program_sources("share_atlas.glsl")
        self.program = ctx.program(vertex_shader=vs, fragment_shader=fs)
        self.program["u_height"].value = h
        self._vao = ctx.vertex_array(self.program, [])
        self._draw_map(ctx, moderngl)
        self.masked = MASK_EMPTY_TEXELS
        if self.masked:
            self._draw_mask(ctx, moderngl)

    def _draw_map(self, ctx, moderngl) -> None:
        """The map: each texel's three vertices and weights (``shaders/share_atlas_map.glsl``), once."""
        from relightviewer.render.shaders import program_sources

        vs, fs, _ = program_sources("share_atlas_map.glsl")
        prog = ctx.program(vertex_shader=vs, fragment_shader=fs)
        depth = ctx.depth_renderbuffer(self.map.size)
        fbo = ctx.framebuffer(color_attachments=[self.map], depth_attachment=depth)
        rows = ctx.buffer(np.ascontiguousarray(self.soup.rows).tobytes())
        corners = ctx.buffer(np.arange(3, dtype=np.float32).tobytes())
        layout = ("2f 2f 2f 1f 4f 3f/i", "in_p0", "in_p1", "in_p2", "in_grow", "in_rect", "in_v")
        vao = ctx.vertex_array(prog, [(corners, "1f", "in_corner"), (rows, *layout)])
        prev, viewport = ctx.fbo, ctx.viewport
        try:
            fbo.use()
            ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<="  # depth: how far outside its triangle a texel is (the nearest one wins)
            fbo.clear(depth=1.0)
            prog["u_size"].value = tuple(float(v) for v in self.map.size)
            if len(self.soup.rows):
                vao.render(moderngl.TRIANGLES, vertices=3, instances=len(self.soup.rows))
        finally:
            ctx.depth_func = "<"
            for obj in (vao, corners, rows, fbo, depth, prog):
                obj.release()
            _restore(ctx, prev, viewport)

    def _draw_mask(self, ctx, moderngl) -> None:
        """The depth of the atlas framebuffer, once: 1 where the map is empty (both halves), 0
        where it holds weights (``EMPTY_MASK`` in ``shaders/share_atlas.glsl``); kept (depth
        writes off) for :meth:`update`'s depth test."""
        from relightviewer.render.shaders import program_sources

        vs, fs, _ = program_sources("share_atlas.glsl", {"EMPTY_MASK": None})
        prog = ctx.program(vertex_shader=vs, fragment_shader=fs)
        vao = ctx.vertex_array(prog, [])
        prev, viewport = ctx.fbo, ctx.viewport
        try:
            self.fbo.use()
            ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "1"  # always: the shader's depth is written wherever it is
            self.fbo.color_mask = (False,) * 4
            self.fbo.depth_mask = True
            self.map.use(_UNIT_MAP)
            prog["u_map"].value = _UNIT_MAP
            prog["u_height"].value = self.plan.size[1]
            vao.render(moderngl.TRIANGLES, vertices=3)
        finally:
            self.fbo.color_mask = (True,) * 4
            self.fbo.depth_mask = False  # the update pass and the clears of constant halves keep it
            ctx.depth_func = "<"
            vao.release()
            prog.release()
            _restore(ctx, prev, viewport)

    def update(self, shares: np.ndarray) -> None:
        """The atlas for the re-meshed part's open shares ``(V, 2, 3)`` (front, back): one
        full-screen pass; the bound framebuffer and viewport are restored afterwards."""
        import moderngl

        v = np.asarray(shares, np.float32).reshape(-1, 2, 3)
        constant = [bool(len(v)) and bool(np.all(v[:, side] == v[0, side])) for side in (0, 1)]
        if not all(constant):  # vertex v's side k: texel 2 v + k
            data = np.zeros((self.shares.size[0] * self.shares.size[1], 4), np.float32)
            data[: 2 * len(v), :3] = v.reshape(-1, 3)
            self.shares.write(data.tobytes())
        ctx = self.ctx
        prev, viewport = ctx.fbo, ctx.viewport
        self.fbo.use()
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        if self.masked:  # only the texels the map fills (depth 0 there; the pass is at 0.5)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = ">"
        else:
            ctx.disable(moderngl.DEPTH_TEST)
        self.map.use(_UNIT_MAP)
        self.shares.use(_UNIT_SHARES)
        self.program["u_map"].value = _UNIT_MAP
        self.program["u_shares"].value = _UNIT_SHARES
        w, h = self.plan.size
        for side in (0, 1):  # a half with one share everywhere (a closed building's inside: 0) is cleared to it
            half = (0, side * h, w, h)
            if constant[side]:
                self.fbo.clear(*(float(c) for c in v[0, side]), 1.0, viewport=half)
            else:
                ctx.viewport = half
                self._vao.render(moderngl.TRIANGLES, vertices=3)
        ctx.enable(moderngl.DEPTH_TEST)  # as a frame draws (SceneRenderer.render_hdr)
        ctx.depth_func = "<"
        _restore(ctx, prev, viewport)

    def use(self, unit: int) -> int:
        """Bind the texture to ``unit`` (returned, for the sampler uniform)."""
        self.texture.use(unit)
        return unit

    def release(self) -> None:
        for obj in (self._vao, self.program, self.fbo, self.depth, self.texture, self.map, self.shares):
            obj.release()


#: Texture units the update pass binds (the frame binds its own before it draws).
_UNIT_MAP, _UNIT_SHARES = 14, 15


def _restore(ctx, prev, viewport) -> None:
    """Bind ``prev`` (the frame's framebuffer) again with its viewport; none, or a released
    one's placeholder, outside a frame."""
    import moderngl

    if isinstance(prev, moderngl.Framebuffer) and not isinstance(prev.mglo, moderngl.InvalidObject):
        prev.use()
        ctx.viewport = viewport


@dataclass
class _Mesh:
    positions: np.ndarray
    normals: np.ndarray
