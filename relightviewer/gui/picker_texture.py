"""The GPU copy of the corner picker's image (main thread, GL).

:class:`PickerTexture` keeps one moderngl texture with the 8-bit preview
(:func:`relightviewer.gui.corner_picker.preview_rgba8`) of the image open in the *Rectify wall
photo* window, registered with the project's ImGui renderer so the panel can draw it with
``imgui.image(imgui.ImTextureRef(texture.glo), size)``.  Call :meth:`PickerTexture.sync` once a
frame before the UI is built: it uploads when a new image was opened (the preview made in the
worker that opened it) and frees the texture when the window was closed.
"""

from __future__ import annotations

import moderngl

from relightviewer.gui.corner_picker import CornerPicker, preview_rgba8

__all__ = ["PickerTexture"]


class PickerTexture:
    """One preview texture for :attr:`relightviewer.gui.state.AppState.picker`.

    Parameters
    ----------
    ctx : moderngl.Context
    imgui_renderer : relightviewer.gui.imgui_renderer.ImGuiRenderer
        The renderer that draws the UI (it must know the texture to bind it).
    """

    def __init__(self, ctx: moderngl.Context, imgui_renderer):
        self.ctx = ctx
        self.renderer = imgui_renderer
        self.texture: moderngl.Texture | None = None
        self._shown: CornerPicker | None = None
        #: uploads done (tests read it: one per image opened, none per frame)
        self.uploads = 0

    def sync(self, picker: CornerPicker | None) -> None:
        """Upload ``picker``'s preview if it is not the one on the GPU; free it when None."""
        if picker is self._shown:
            if picker is not None:
                picker.texture_id = self.texture.glo
            return
        self.release()
        if picker is None:
            return
        limit = int(self.ctx.info.get("GL_MAX_TEXTURE_SIZE", 4096) or 4096)
        rgba = picker.preview  # made in the worker that opened the image
        if rgba is None or max(rgba.shape[:2]) > limit:
            rgba = preview_rgba8(picker.image, picker.hdr, max_size=min(limit, 2048))
        h, w = rgba.shape[:2]
        # top row first: ImGui's uv (0, 0) is the image's top-left corner
        tex = self.ctx.texture((w, h), 4, rgba.tobytes())
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False
        self.renderer.register_texture(tex)
        self.texture, self._shown = tex, picker
        picker.texture_id = tex.glo
        self.uploads += 1

    def release(self) -> None:
        """Free the texture (safe to call twice)."""
        if self.texture is not None:
            self.renderer.remove_texture(self.texture)
            self.texture.release()
        self.texture, self._shown = None, None
