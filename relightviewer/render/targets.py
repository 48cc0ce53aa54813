"""The renderer's frame targets (moderngl): the float32 HDR colour, its 8-bit twin, depth; read-back.

One framebuffer with two colour attachments (``shaders/include/output.glsl``): float32 linear
HDR (never float16: a sun is brighter than 65504) and ``RGBA8`` tone-mapped, plus a depth
renderbuffer; a second framebuffer holds the 8-bit texture alone for the tone-mapping pass, a
third the 8-bit texture and the depth for frames that write no HDR (:meth:`FrameTargets.begin`).
The HDR target is ``RGBA32F``, or ``RGB32F`` with ``hdr_alpha=False`` (the renderer's choice on
software GL, where the three-channel target is ~3 % fewer instructions per 1080p frame on
llvmpipe; the GL spec does not require RGB32F to be renderable, so GPUs keep RGBA32F).  The
frame's alpha (the background's opacity) then lives in the 8-bit target only, and the
tone-mapping pass leaves it there (:attr:`hdr_alpha`).
Read-back flips rows so that row 0 is the top of the image.

:class:`HdrOnDemand`: the interactive viewer shows the 8-bit target only, so a frame that only
moves the camera leaves the HDR attachment masked (its write was ~7 % of a default 1080p frame's
instructions on llvmpipe, benchmarks/render.md 2026-12-21 20:30); whatever reads the HDR frame
(an exposure change's tone-mapping pass, read-back, the cursor readout) has the renderer draw it
first, the same frame with the HDR attachment on (the readout: that one pixel, scissored).
Such camera-only frames draw their background from an 8-bit tone-mapped cube (approximate at
high-contrast texel edges, benchmarks/render.md 2026-12-21 22:45); the same frame asked for a
second time, and any read-back, is drawn exactly.
"""

from __future__ import annotations

import copy
import math

import moderngl
import numpy as np

__all__ = ["FrameTargets", "HdrOnDemand", "tonemap_array"]


class HdrOnDemand:
    """Whether the HDR target holds the last frame, and what to draw when it does not.

    ``enabled`` (default): a frame whose key differs from the previous frame's in the camera
    alone skips the HDR write (an orbit, a zoom); the first frame, and any other change (the
    lighting, settings, the size), writes it, so a one-off render or an auto exposure never
    draws twice.  Such a frame may also take its background from the tone-mapped display cube
    (:class:`~relightviewer.render.background.DisplayBackground`): it is then
    :attr:`approximate`, and the same frame asked for again (the camera stopped: the viewer
    draws every display frame) is drawn once more with the HDR target and the exact background,
    as is any read-back of it."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = bool(enabled)
        #: the HDR target holds the frame the 8-bit target shows
        self.valid = False
        #: the 8-bit target's background came from the display cube (not the exact pass)
        self.approximate = False
        self._frame: tuple | None = None

    def kept(self, key: tuple, previous: tuple | None, hdr: bool) -> bool:
        """Whether the frame drawn last (of key ``previous``) serves a frame of ``key``
        (``hdr``: one that needs the HDR target): the same key, and the HDR target written or
        not needed and the 8-bit frame exact."""
        return key == previous and (self.valid or not (hdr or self.approximate))

    def skip(self, key: tuple, previous: tuple | None) -> bool:
        """Whether a frame of ``key`` after one of ``previous`` may leave the HDR target unwritten
        (keys ``(camera, rest)``: :meth:`relightviewer.render.renderer.SceneRenderer._frame_key`):
        the camera moved and nothing else changed."""
        return self.enabled and previous is not None and key[1] == previous[1] and key[0] != previous[0]

    def drawn(self, hdr: bool, camera, settings, width: int, height: int, lighting, approximate: bool = False) -> None:
        """A whole frame was drawn, with (``hdr``) or without the HDR target (``approximate``:
        its background from the display cube); a copy of its arguments is kept for
        :meth:`missing`."""
        self.valid = bool(hdr)
        self.approximate = bool(approximate) and not hdr
        self._frame = None if hdr else (copy.deepcopy(camera), settings.copy(), width, height, lighting)

    def missing(self) -> tuple | None:
        """``(camera, settings, width, height, lighting)`` of the last frame when its HDR target
        was not written, else ``None``."""
        return None if self.valid else self._frame


class FrameTargets:
    """Render targets of one size, re-made when the size changes."""

    def __init__(self, ctx: moderngl.Context, hdr_alpha: bool = True) -> None:
        self.ctx = ctx
        #: whether the HDR target holds the alpha (RGBA32F) or not (RGB32F)
        self.hdr_alpha = bool(hdr_alpha)
        self.size: tuple[int, int] | None = None
        self.hdr_tex = self.ldr_tex = self.depth = self.hdr_fbo = self.ldr_fbo = self.ldr_depth_fbo = None

    def ensure(self, width: int, height: int) -> bool:
        """Targets of ``width`` × ``height``; returns whether they were (re)made."""
        if width < 1 or height < 1:
            raise ValueError(f"render size must be positive, got {width}x{height}")
        if self.size == (width, height):
            return False
        self._check_size(width, height)
        self.release()
        ctx = self.ctx
        self.hdr_tex = ctx.texture((width, height), 4 if self.hdr_alpha else 3, dtype="f4")
        self.hdr_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.ldr_tex = ctx.texture((width, height), 4)
        self.ldr_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.depth = ctx.depth_renderbuffer((width, height))
        self.hdr_fbo = ctx.framebuffer([self.hdr_tex, self.ldr_tex], self.depth)
        self.ldr_fbo = ctx.framebuffer([self.ldr_tex])
        self.ldr_depth_fbo = ctx.framebuffer([self.ldr_tex], self.depth)
        self.size = (width, height)
        return True

    def begin(self, hdr: bool, pixel: tuple[int, int] | None = None) -> moderngl.Framebuffer:
        """Bind the framebuffer a frame draws into, its depth cleared and colour left as it is:
        both attachments (``hdr``), or the 8-bit one alone with the depth (:attr:`ldr_depth_fbo`,
        a camera-only frame: the programs' ``LDR_ONLY`` variants, no float output at all;
        2.5 % fewer instructions per default 1080p frame on llvmpipe than the float attachment
        masked); ``pixel``: that pixel only (the framebuffer's scissor, which the caller resets)."""
        fbo = self.hdr_fbo if hdr else self.ldr_depth_fbo
        off, on = ((False,) * 4, (False,) * 4), ((True,) * 4, (True,) * 4)
        fbo.color_mask = off if hdr else off[0]
        fbo.clear(depth=1.0, viewport=pixel and (*pixel, 1, 1))
        fbo.color_mask = on if hdr else on[0]
        fbo.scissor = pixel and (*pixel, 1, 1)
        fbo.use()
        return fbo

    def _check_size(self, width: int, height: int) -> None:
        """Refuse a size the driver cannot make (``GL_MAX_TEXTURE_SIZE``, ``GL_MAX_VIEWPORT_DIMS``)
        or whose targets and read-backs exceed the memory budget (:mod:`relightviewer.imageio.budget`:
        RGBA float32 + RGBA8 + depth on the GPU, the float32 and 8-bit frames read back)."""
        from relightviewer.errors import InputError
        from relightviewer.imageio.budget import format_bytes, memory_budget

        info = self.ctx.info
        limit = int(info.get("GL_MAX_TEXTURE_SIZE", 16384))
        vw, vh = (int(v) for v in info.get("GL_MAX_VIEWPORT_DIMS", (limit, limit)))
        if width > min(limit, vw) or height > min(limit, vh):
            raise InputError(f"render size {width}x{height} is larger than this OpenGL driver allows "
                             f"({min(limit, vw)}x{min(limit, vh)})")  # fmt: skip
        need = width * height * (16 + 4 + 4 + 12 + 3)
        if need > memory_budget():
            raise InputError(f"render size {width}x{height} needs {format_bytes(need)}, more than the memory "
                             f"budget of {format_bytes(memory_budget())} (set RELIGHTVIEWER_MEMORY_LIMIT to raise "
                             "it)")  # fmt: skip

    def _check(self) -> tuple[int, int]:
        if self.hdr_fbo is None:
            raise RuntimeError("nothing rendered yet")
        return self.size

    def read_hdr(self, max_size: int | None = None) -> np.ndarray:
        """The linear HDR frame ``(H, W, 3) float32``, row 0 = top; with ``max_size`` the first mip
        level whose sides are ``<= max_size`` (each texel the mean of a ``2^L × 2^L`` block, built
        on the GPU) — auto exposure without reading the whole frame."""
        w, h = self._check()
        if max_size is not None:
            if isinstance(max_size, bool) or int(max_size) != max_size or max_size < 1:
                raise ValueError(f"max_size must be a positive integer, got {max_size!r}")
            level = 0
            while max(w >> level, 1) > max_size or max(h >> level, 1) > max_size:
                level += 1
            if level > 0:
                self.hdr_tex.build_mipmaps(0, level)
                self.hdr_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
                lw, lh = max(w >> level, 1), max(h >> level, 1)
                data = self.hdr_tex.read(level=level)
                n = self.hdr_tex.components
                return np.flipud(np.frombuffer(data, np.float32).reshape(lh, lw, n)[..., :3]).copy()
        data = self.hdr_fbo.read(components=3, dtype="f4", attachment=0)
        return np.flipud(np.frombuffer(data, np.float32).reshape(h, w, 3)).copy()

    def read_ldr(self, alpha: bool = False) -> np.ndarray:
        """The 8-bit target ``(H, W, 3) uint8`` (``alpha``: ``(H, W, 4)`` RGBA), row 0 = top."""
        w, h = self._check()
        n = 4 if alpha else 3
        data = self.ldr_fbo.read(components=n, attachment=0)
        return np.flipud(np.frombuffer(data, np.uint8).reshape(h, w, n)).copy()

    def hdr_at(self, x: float, y: float) -> np.ndarray | None:
        """Linear HDR value ``(3,) float32`` at pixel ``(x, y)`` (top-left origin), or ``None``
        outside the frame or before the first frame."""
        pixel = self.gl_pixel(x, y)
        if pixel is None:
            return None
        data = self.hdr_fbo.read(viewport=(*pixel, 1, 1), components=3, dtype="f4", attachment=0)
        return np.frombuffer(data, np.float32).copy()

    def gl_pixel(self, x: float, y: float) -> tuple[int, int] | None:
        """GL window coordinates ``(x, y)`` (bottom-left origin) of pixel ``(x, y)`` (top-left
        origin), or ``None`` outside the frame or before the first frame."""
        if self.hdr_fbo is None or not (math.isfinite(x) and math.isfinite(y)):
            return None
        w, h = self.size
        ix, iy = int(math.floor(x)), int(math.floor(y))
        return (ix, h - 1 - iy) if 0 <= ix < w and 0 <= iy < h else None

    def release(self) -> None:
        for obj in (self.hdr_fbo, self.ldr_depth_fbo, self.hdr_tex, self.depth, self.ldr_fbo, self.ldr_tex):
            if obj is not None:
                obj.release()
        self.hdr_fbo = self.hdr_tex = self.depth = self.ldr_fbo = self.ldr_tex = self.ldr_depth_fbo = None
        self.size = None


def tonemap_array(ctx: moderngl.Context, hdr: np.ndarray, tonemap_pass) -> np.ndarray:
    """``(H, W, 3) uint8`` (row 0 = top): an ``(H, W, 3)`` HDR array uploaded as a float32
    texture and drawn by ``tonemap_pass(source, fbo, viewport)`` into a scratch 8-bit target."""
    hdr = np.ascontiguousarray(np.flipud(np.asarray(hdr, dtype=np.float32)))
    h, w = hdr.shape[:2]
    src = ctx.texture((w, h), 3, hdr.tobytes(), dtype="f4")
    src.filter = (moderngl.NEAREST, moderngl.NEAREST)
    dst = ctx.texture((w, h), 4)
    fbo = ctx.framebuffer([dst])
    try:
        tonemap_pass(src, fbo, (0, 0, w, h))
        data = fbo.read(components=3, attachment=0)
    finally:
        fbo.release()
        dst.release()
        src.release()
    return np.flipud(np.frombuffer(data, np.uint8).reshape(h, w, 3)).copy()
