"""Base textures of a scene on the GPU (moderngl): uploaded on first use, keyed by the array.

Each linear ``(H, W, 3)`` image becomes an RGBA32F mip-mapped, repeating texture (alpha 1:
llvmpipe filters 4-channel float texels on a faster path than RGB32F, the values are the same).
A radiance map shown as a base texture is scaled so that its 99th-percentile pixel is 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

__all__ = ["TextureCache", "GpuTexture", "rgba"]


def rgba(image: np.ndarray) -> np.ndarray:
    """``(..., 3)`` float32 → ``(..., 4)`` with alpha 1."""
    out = np.ones(image.shape[:-1] + (4,), np.float32)
    out[..., :3] = image[..., :3]
    return out


@dataclass
class GpuTexture:
    texture: moderngl.Texture
    scale: float = 1.0


class TextureCache:
    """The uploaded base textures of the current scene, keyed by ``id(array)`` (arrays are never
    modified in place; :meth:`clear` after one was)."""

    def __init__(self, ctx: moderngl.Context, *, min_filter: int, anisotropy: float) -> None:
        self.ctx = ctx
        self.min_filter = min_filter
        self.anisotropy = anisotropy
        self._textures: dict[int, GpuTexture] = {}
        self._refs: list[np.ndarray] = []  # keep arrays alive while their id() keys are used
        self._white = ctx.texture((1, 1), 4, np.ones(4, np.float32).tobytes(), dtype="f4")

    def get(self, image: np.ndarray | None, kind: str = "texture") -> GpuTexture:
        """The texture of ``image`` (``None``: white), uploaded now on first use; ``kind`` is
        ``"radiance"`` for a radiance map (normalised) or ``"texture"``."""
        if image is None:
            return GpuTexture(self._white, 1.0)
        tex = self._textures.get(id(image))
        if tex is not None:
            return tex
        from relightviewer.validate import check_image

        img = np.asarray(image)
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        # a bad texel must not stop the frame: set to 0 with a warning
        img = check_image(img, f"base texture ({kind})", finite="repair")
        img = np.ascontiguousarray(np.flipud(img))  # v = 0 at the bottom
        h, w = img.shape[:2]
        t = self.ctx.texture((w, h), 4, rgba(img).tobytes(), dtype="f4")
        t.repeat_x = t.repeat_y = True
        t.build_mipmaps()
        t.filter = (self.min_filter, moderngl.LINEAR)
        t.anisotropy = self.anisotropy
        scale = 1.0
        if kind == "radiance":
            peak = float(np.percentile(img.max(axis=2), 99.0))
            scale = 1.0 / peak if peak > 0 else 1.0
        tex = GpuTexture(t, scale)
        self._textures[id(image)] = tex
        self._refs.append(image)
        return tex

    def for_part(self, scene, part, wall_mode: str) -> tuple[GpuTexture, GpuTexture, GpuTexture]:
        """The three textures a part's shader reads: its base texture thrice, or for a wall
        texture set the map of ``wall_mode`` thrice — or radiance, reflectance and texture for
        ``"compare"`` (the thirds)."""
        ts = scene.texture_sets.get(part.texture_set) if (scene is not None and part.texture_set) else None
        if ts is None:
            t = self.get(part.texture)
            return t, t, t

        def pick(mode):
            image = ts.get(mode)
            return self.get(image, "radiance" if image is not None and image is ts.radiance else "texture")

        if wall_mode == "compare":
            return pick("radiance"), pick("reflectance"), pick("texture")
        t = pick(wall_mode)
        return t, t, t

    def clear(self) -> None:
        """Free every uploaded texture (they are uploaded again from the arrays on next use)."""
        for t in self._textures.values():
            t.texture.release()
        self._textures = {}
        self._refs = []

    def release(self) -> None:
        self.clear()
        self._white.release()
