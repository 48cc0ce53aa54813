"""Numpy reference of the GPU tone mapping (shaders/include/tonemap.glsl).

``LDR = clamp(N·(H·2^exposure)^(1/gamma), 0, N)`` with ``N = 255`` (the thesis's equation),
optionally with a curve (Reinhard, ACES-fitted, AgX-like) applied to ``x = H·2^exposure``
first.  Used by tests to check the shader and by code that needs the same mapping on the CPU.
Output codes are rounded to the nearest integer as an 8-bit unorm render target does.
"""

from __future__ import annotations

import numpy as np

from relightviewer.render.settings import LDR_LEVELS, TONEMAPS

__all__ = ["tonemap_reference", "tonemap_levels", "TONEMAP_IDS"]

#: Operator name → the value of the shaders' ``TONEMAP_OP`` define (one program variant each).
#: The one table of the ids: :func:`relightviewer.render.shaders.program_sources` gives every
#: program ``#define TONEMAP_<NAME> <id>`` from it, and ``shaders/include/tonemap.glsl``
#: compares ``TONEMAP_OP`` with those names, so a new operator is an entry in
#: :data:`~relightviewer.render.settings.TONEMAPS` (and :func:`_curve`) plus its GLSL branch.
TONEMAP_IDS = {name: i for i, name in enumerate(TONEMAPS)}

_AGX_INSET = np.array(
    [
        [0.842479062253094, 0.0423282422610123, 0.0423756549057051],
        [0.0784335999999992, 0.878468636469772, 0.0784336],
        [0.0792237451477643, 0.0791661274605434, 0.879142973793104],
    ]
).T  # GLSL mat3 constructors are column-major
_AGX_OUTSET = np.array(
    [
        [1.19687900512017, -0.0528968517574562, -0.0529716355144438],
        [-0.0980208811401368, 1.15190312990417, -0.0980434501171241],
        [-0.0990297440797205, -0.0989611768448433, 1.15107367264116],
    ]
).T


def _curve(x: np.ndarray, op: str) -> np.ndarray:
    if op == "gamma":
        return x
    if op == "reinhard":
        return x / (1.0 + x)
    if op == "aces":
        return np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)
    if op == "agx":
        v = np.maximum(x, 1e-10) @ _AGX_INSET.T
        v = np.clip((np.log2(v) + 12.47393) / (4.026069 + 12.47393), 0.0, 1.0)
        v2 = v * v
        v4 = v2 * v2
        v = 15.5 * v4 * v2 - 40.14 * v4 * v + 31.96 * v4 - 6.868 * v2 * v + 0.4298 * v2 + 0.1191 * v - 0.00232
        v = v @ _AGX_OUTSET.T
        return np.clip(v, 0.0, 1.0) ** 2.2
    raise ValueError(f"unknown tone mapper {op!r}; choose one of {', '.join(TONEMAPS)}")


def tonemap_levels(
    hdr: np.ndarray, exposure: float = 0.0, gamma: float = 2.2, op: str = "gamma", levels: float = LDR_LEVELS
) -> np.ndarray:
    """Continuous LDR levels in [0, N], float64, same shape as ``hdr`` (..., 3)."""
    if gamma <= 0:
        raise ValueError(f"gamma must be > 0, got {gamma}")
    x = np.maximum(np.asarray(hdr, dtype=np.float64), 0.0) * 2.0 ** float(exposure)
    x = _curve(x, op)
    with np.errstate(over="ignore"):
        return np.clip(levels * np.power(x, 1.0 / gamma), 0.0, levels)


def tonemap_reference(hdr: np.ndarray, exposure: float = 0.0, gamma: float = 2.2, op: str = "gamma") -> np.ndarray:
    """8-bit codes ``uint8`` of :func:`tonemap_levels` (N = 255, rounded to nearest)."""
    return np.rint(tonemap_levels(hdr, exposure, gamma, op)).astype(np.uint8)
