"""Draw Dear ImGui 1.92 draw data with moderngl (the project's own ImGui renderer backend).

moderngl-window's bundled integration calls the atlas API that ImGui 1.92 removed
(``get_tex_data_as_rgba32``), so it cannot be used with imgui-bundle >= 1.92.  This module
implements the 1.92 *texture protocol* instead (``ImGuiBackendFlags_RendererHasTextures``):
ImGui owns the pixels of its textures (the font atlas, grown on demand) and every frame asks
the renderer, through ``ImDrawData.textures``, to create, update or destroy their GPU copies;
draw commands then name a texture by the id the renderer gave it (here: the GL texture
name, ``texture.glo``).

Your own moderngl textures can be shown with ``imgui.image(imgui.ImTextureRef(tex.glo), size)``;
call :meth:`ImGuiRenderer.register_texture` once so the renderer can bind them.

The GLSL program is ``shaders/imgui.glsl``, loaded like the scene's programs
(:func:`relightviewer.render.shaders.program_sources`).

The renderer draws into whatever framebuffer is bound (``ctx.fbo``): the window, or an
offscreen framebuffer in tests.  It changes the blend, scissor and enable state while it
draws and leaves ``enable_only(NOTHING)`` and no scissor behind; callers that depend on state
set it every frame (the scene renderer does).

References
----------
Dear ImGui 1.92 changelog, "Textures: added ImGuiBackendFlags_RendererHasTextures";
``imgui/backends/imgui_impl_opengl3.cpp`` (``ImGui_ImplOpenGL3_UpdateTexture``) which this
module follows.
"""

from __future__ import annotations

import ctypes

import moderngl
import numpy as np
from imgui_bundle import imgui

from relightviewer.render.shaders import program_sources

__all__ = ["ImGuiRenderer"]

_INITIAL_VERTICES = 1 << 15
_INITIAL_INDICES = 1 << 16


class ImGuiRenderer:
    """Render ImGui draw data into the bound moderngl framebuffer.

    Parameters
    ----------
    ctx : moderngl.Context
        The GL context the UI is drawn in (a window's, or a standalone EGL context).

    Notes
    -----
    Create it after ``imgui.create_context()`` and before the first ``imgui.new_frame()``:
    it sets ``io.backend_flags |= RendererHasTextures`` and the maximum texture size, which
    ImGui must know before it builds the font atlas.  GPU objects are created here and freed
    in :meth:`shutdown`, nowhere else.
    """

    def __init__(self, ctx: moderngl.Context):
        if imgui.get_current_context() is None:
            raise RuntimeError("create the ImGui context (imgui.create_context()) before the renderer")
        self.ctx = ctx
        self.io = imgui.get_io()
        self.io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        max_size = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 4096))
        platform_io = imgui.get_platform_io()
        platform_io.renderer_texture_max_width = max_size
        platform_io.renderer_texture_max_height = max_size

        vertex_shader, fragment_shader, _ = program_sources("imgui.glsl")
        self._program = ctx.program(vertex_shader=vertex_shader, fragment_shader=fragment_shader)
        self._program["Texture"].value = 0
        self._proj = self._program["ProjMtx"]
        self._vbo = ctx.buffer(reserve=imgui.VERTEX_SIZE * _INITIAL_VERTICES, dynamic=True)
        self._ibo = ctx.buffer(reserve=imgui.INDEX_SIZE * _INITIAL_INDICES, dynamic=True)
        self._vao = self._make_vao()
        #: GL name -> moderngl texture, for ImGui's own textures and registered user textures.
        self._textures: dict[int, moderngl.Texture] = {}
        #: GL names of textures this renderer created for ImGui (freed on want_destroy/shutdown).
        self._owned: set[int] = set()
        #: counters, for tests and the frame-cost benchmark
        self.stats = {"created": 0, "updated": 0, "destroyed": 0, "draw_calls": 0}

    # -- GPU objects -------------------------------------------------------------------------

    def _make_vao(self) -> moderngl.VertexArray:
        return self.ctx.vertex_array(
            self._program,
            [(self._vbo, "2f 2f 4f1", "Position", "UV", "Color")],
            index_buffer=self._ibo,
            index_element_size=imgui.INDEX_SIZE,
        )

    def _ensure_capacity(self, vertex_bytes: int, index_bytes: int) -> None:
        if vertex_bytes <= self._vbo.size and index_bytes <= self._ibo.size:
            return
        self._vao.release()
        if vertex_bytes > self._vbo.size:
            self._vbo.orphan(max(vertex_bytes, 2 * self._vbo.size))
        if index_bytes > self._ibo.size:
            self._ibo.orphan(max(index_bytes, 2 * self._ibo.size))
        self._vao = self._make_vao()

    def register_texture(self, texture: moderngl.Texture) -> imgui.ImTextureRef:
        """Make a moderngl texture drawable by ``imgui.image``; returns its ``ImTextureRef``."""
        self._textures[texture.glo] = texture
        return imgui.ImTextureRef(texture.glo)

    def remove_texture(self, texture: moderngl.Texture) -> None:
        """Forget a texture registered with :meth:`register_texture` (the caller releases it)."""
        self._textures.pop(texture.glo, None)

    # -- ImGui 1.92 texture protocol -----------------------------------------------------------

    def update_textures(self, textures) -> None:
        """Act on every texture request ImGui made this frame (create / update / destroy)."""
        for tex in textures:
            status = tex.status
            if status == imgui.ImTextureStatus.ok or status == imgui.ImTextureStatus.destroyed:
                continue
            if status == imgui.ImTextureStatus.want_create:
                self._create(tex)
            elif status == imgui.ImTextureStatus.want_updates:
                self._update(tex)
            elif status == imgui.ImTextureStatus.want_destroy:
                self._destroy(tex)

    @staticmethod
    def _pixels(tex) -> np.ndarray:
        if tex.format != imgui.ImTextureFormat.rgba32:
            raise RuntimeError(f"ImGui texture #{tex.unique_id}: unsupported format {tex.format}")
        return tex.get_pixels_array().reshape(tex.height, tex.width, 4)

    def _create(self, tex) -> None:
        gl_tex = self.ctx.texture((tex.width, tex.height), 4, data=self._pixels(tex).tobytes())
        # ImGui needs bilinear sampling (anti-aliased lines are baked into the atlas).
        gl_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        gl_tex.repeat_x = gl_tex.repeat_y = False
        self._textures[gl_tex.glo] = gl_tex
        self._owned.add(gl_tex.glo)
        tex.set_tex_id(gl_tex.glo)
        tex.status = imgui.ImTextureStatus.ok
        self.stats["created"] += 1

    def _update(self, tex) -> None:
        gl_tex = self._textures.get(tex.tex_id)
        if gl_tex is None or gl_tex.size != (tex.width, tex.height):
            # Unknown or resized: recreate from the full pixels.
            if gl_tex is not None:
                self._release_owned(tex.tex_id)
            self._create(tex)
            return
        pixels = self._pixels(tex)
        for r in tex.updates:
            block = np.ascontiguousarray(pixels[r.y : r.y + r.h, r.x : r.x + r.w])
            gl_tex.write(block.tobytes(), viewport=(r.x, r.y, r.w, r.h))
        tex.status = imgui.ImTextureStatus.ok
        self.stats["updated"] += 1

    def _release_owned(self, glo: int) -> None:
        gl_tex = self._textures.pop(glo, None)
        if gl_tex is not None and glo in self._owned:
            self._owned.discard(glo)
            gl_tex.release()

    def _destroy(self, tex) -> None:
        self._release_owned(tex.tex_id)
        tex.set_tex_id(0)
        tex.status = imgui.ImTextureStatus.destroyed
        self.stats["destroyed"] += 1

    def _texture_for(self, glo: int) -> moderngl.Texture:
        texture = self._textures.get(glo)
        if texture is None:
            # A texture drawn by name but never registered (e.g. made by another library):
            # wrap the GL name once so it can be bound.
            texture = self.ctx.external_texture(glo, (1, 1), 4, 0, "f1")
            self._textures[glo] = texture
        return texture

    # -- drawing -------------------------------------------------------------------------------

    def render(self, draw_data) -> None:
        """Upload texture changes and draw ``draw_data`` (from ``imgui.get_draw_data()``)."""
        if draw_data.textures is not None:
            self.update_textures(draw_data.textures)
        display_w, display_h = draw_data.display_size
        scale_x, scale_y = draw_data.framebuffer_scale
        fb_w, fb_h = int(display_w * scale_x), int(display_h * scale_y)
        if fb_w <= 0 or fb_h <= 0 or draw_data.cmd_lists_count == 0:
            return
        left, top = draw_data.display_pos
        right, bottom = left + display_w, top + display_h
        self._proj.value = (
            2.0 / (right - left), 0.0, 0.0, 0.0,
            0.0, 2.0 / (top - bottom), 0.0, 0.0,
            0.0, 0.0, -1.0, 0.0,
            (right + left) / (left - right), (top + bottom) / (bottom - top), 0.0, 1.0,
        )  # fmt: skip

        ctx = self.ctx
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_equation = moderngl.FUNC_ADD
        # Premultiplied-correct alpha for colour, and keep the target's alpha sensible.
        ctx.blend_func = (
            moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA,
        )  # fmt: skip
        ctx.viewport = (0, 0, fb_w, fb_h)

        vertex_size, index_size = imgui.VERTEX_SIZE, imgui.INDEX_SIZE
        for draw_list in draw_data.cmd_lists:
            n_vtx, n_idx = draw_list.vtx_buffer.size(), draw_list.idx_buffer.size()
            self._ensure_capacity(n_vtx * vertex_size, n_idx * index_size)
            # Write straight from ImGui's memory (no Python-side copy).
            vtx = (ctypes.c_byte * (n_vtx * vertex_size)).from_address(draw_list.vtx_buffer.data_address())
            idx = (ctypes.c_byte * (n_idx * index_size)).from_address(draw_list.idx_buffer.data_address())
            self._vbo.write(vtx)
            self._ibo.write(idx)
            for cmd in draw_list.cmd_buffer:
                if cmd.elem_count == 0:
                    continue
                x0 = (cmd.clip_rect.x - left) * scale_x
                y0 = (cmd.clip_rect.y - top) * scale_y
                x1 = (cmd.clip_rect.z - left) * scale_x
                y1 = (cmd.clip_rect.w - top) * scale_y
                if x1 <= x0 or y1 <= y0:
                    continue
                self._texture_for(cmd.get_tex_id()).use(0)
                ctx.scissor = (int(x0), int(fb_h - y1), int(x1 - x0), int(y1 - y0))
                self._vao.render(moderngl.TRIANGLES, vertices=cmd.elem_count, first=cmd.idx_offset)
                self.stats["draw_calls"] += 1
        ctx.scissor = None
        ctx.enable_only(moderngl.NOTHING)
        ctx.blend_func = moderngl.DEFAULT_BLENDING

    def shutdown(self) -> None:
        """Free every GPU object the renderer made and tell ImGui its textures are gone."""
        platform_io = imgui.get_platform_io()
        for tex in platform_io.textures:
            if tex.status != imgui.ImTextureStatus.destroyed and tex.tex_id in self._owned:
                self._destroy(tex)
        for glo in list(self._owned):
            self._release_owned(glo)
        self._textures.clear()
        self.io.backend_flags &= ~imgui.BackendFlags_.renderer_has_textures
        self._vao.release()
        self._vbo.release()
        self._ibo.release()
        self._program.release()
