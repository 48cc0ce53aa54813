"""Environment cube maps on the GPU (moderngl), uploaded from the lighting session's values.

Each :class:`~relightviewer.lighting.session.Environment` (an immutable cube array with its
glossy levels, keyed by ``(probe, version, whole | sun-free)``) is uploaded the first time a frame
uses it as an RGBA32F mip-mapped cube (``LINEAR_MIPMAP_LINEAR``; alpha 1, llvmpipe's fast float
path) and freed once no lighting session holds that environment any more (a weak reference).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import moderngl
import numpy as np

from relightviewer.render.textures import rgba

__all__ = ["EnvironmentCache", "GpuEnvironment"]


@dataclass
class GpuEnvironment:
    """An uploaded environment: its cube, its glossy levels and a weak reference to its source."""

    owner: weakref.ref
    cube: moderngl.TextureCube
    glossy: list
    size: int
    max_lod: float

    def glossy_levels(self, roughness: float):
        """``(cube_lo, cube_hi, mix, lod)`` for a roughness: the two prefiltered levels around it
        and their blend, or the environment at mip ``roughness · max_lod`` without levels."""
        if not self.glossy:
            return self.cube, self.cube, 0.0, float(roughness) * self.max_lod
        x = min(max(float(roughness), 0.0), 1.0) * (len(self.glossy) - 1)
        lo = int(math.floor(x))
        hi = min(lo + 1, len(self.glossy) - 1)
        return self.glossy[lo], self.glossy[hi], x - lo, 0.0

    def release(self) -> None:
        self.cube.release()
        for t in self.glossy:
            t.release()


class EnvironmentCache:
    """The uploaded environments of one context; ``stats["probe_uploads"]`` counts uploads."""

    def __init__(self, ctx: moderngl.Context, stats: dict) -> None:
        self.ctx = ctx
        self.stats = stats
        self._envs: dict[tuple, GpuEnvironment] = {}

    def get(self, env) -> GpuEnvironment:
        """The uploaded cube of ``env`` (uploaded now on first use); environments no session
        holds any more are freed first."""
        for key in [k for k, g in self._envs.items() if g.owner() is None]:
            self._envs.pop(key).release()
        gpu = self._envs.get(env.key)
        if gpu is None or gpu.owner() is not env:
            if gpu is not None:
                gpu.release()
            gpu = GpuEnvironment(weakref.ref(env), self._cube(env.cube), [self._cube(g) for g in env.glossy],
                                 env.size, env.max_lod)  # fmt: skip
            self._envs[env.key] = gpu
            self.stats["probe_uploads"] = self.stats.get("probe_uploads", 0) + 1
        return gpu

    def upload(self, envs) -> None:
        """Upload every environment of ``envs`` not on the GPU yet (e.g. all a session holds, so
        that switching between them later costs no upload: a time-of-day step, a blend)."""
        for env in envs:
            self.get(env)

    def _cube(self, cube: np.ndarray) -> moderngl.TextureCube:
        n = cube.shape[1]
        tex = self.ctx.texture_cube((n, n), 4, rgba(np.asarray(cube, np.float32)).tobytes(), dtype="f4")
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        return tex

    def __len__(self) -> int:
        return len(self._envs)

    def release(self) -> None:
        for gpu in self._envs.values():
            gpu.release()
        self._envs = {}
