"""Numpy reference of the GPU tone mapping (shaders/include/tonemap.glsl).

``LDR = clamp(N·(H·2^exposure)^(1/gamma), 0, N)`` with ``N = 255`` (the thesis's equation),
optionally with a curve (Reinhard, ACES-fitted, AgX-like) applied to ``x = H·2^exposure``
first.  Used by tests to check the shader and by code that needs the same mapping on the CPU.
Output codes are rounded to the nearest integer as an 8-bit unorm render target does.

``"ev"`` is no tone mapper but the false-colour exposure view (:func:`false_colour`): one colour
per stop of luminance from mid-grey.  :func:`clip_luminance` gives the HDR luminances a tone
mapper turns black and white (the exposure histogram's clipping marks).
"""

from __future__ import annotations

import numpy as np

from relightviewer.render.settings import LDR_LEVELS, TONEMAPS

__all__ = ["tonemap_reference", "tonemap_levels", "false_colour", "clip_luminance", "LUMINANCE",
           "EV_STOPS", "TONEMAP_IDS"]

#: Operator name → the value of the shaders' ``TONEMAP_OP`` define (one program variant each).
#: The one table of the ids: :func:`relightviewer.render.shaders.program_sources` gives every
#: program ``#define TONEMAP_<NAME> <id>`` from it, and ``shaders/include/tonemap.glsl``
#: compares ``TONEMAP_OP`` with those names, so a new operator is an entry in
#: :data:`~relightviewer.render.settings.TONEMAPS` (and :func:`_curve`) plus its GLSL branch.
TONEMAP_IDS = {name: i for i, name in enumerate(TONEMAPS)}

#: Rec. 709 luminance weights (the cursor readout's, the histogram's, the false colour's).
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
#: The false colour's range: stops from mid-grey (0.18) with a hue; below black, above white.
EV_STOPS = 6
#: Mid-grey, the false colour's 0 EV.
MID_GREY = 0.18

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


def false_colour(x: np.ndarray) -> np.ndarray:
    """The false-colour exposure view of ``x = H·2^exposure`` ``(..., 3)``: display values in
    [0, 1], float64 (shaders/include/tonemap.glsl ``tm_false_colour``).

    The stop ``k = round(log2(Y / 0.18))`` of the luminance ``Y`` picks the colour: black for
    ``k < -6`` (crushed), white for ``k > 6`` (blown), between them the hue ``(6 - k)·22.5°``
    (red at +6, green at 0 = mid-grey, violet at -6) at full saturation and value.
    """
    y = np.maximum(np.asarray(x, np.float64), 0.0) @ LUMINANCE
    with np.errstate(divide="ignore"):
        stop = np.floor(np.log2(np.maximum(y, 1e-30) / MID_GREY) + 0.5)
    h = (EV_STOPS - stop) * (4.5 / (2 * EV_STOPS))
    rgb = np.clip(np.abs(np.mod(h[..., None] + np.array([0.0, 4.0, 2.0]), 6.0) - 3.0) - 1.0, 0.0, 1.0)
    rgb[stop < -EV_STOPS] = 0.0
    rgb[stop > EV_STOPS] = 1.0
    return rgb


def clip_luminance(exposure: float = 0.0, gamma: float = 2.2, op: str = "gamma") -> tuple[float | None, float | None]:
    """``(black, white)``: the HDR luminances below which a grey pixel comes out code 0 and from
    which it comes out 255 (:func:`tonemap_reference`), or ``None`` where the mapper never gets
    there within ±60 stops.  For ``"ev"`` the false colour's black and white bands.

    Found on the grey ramp ``2^(-60 ... 60)`` in 1/64 stop steps, so each value is within 1/64
    stop (1.1 %) of the exact one, on the side that does clip.
    """
    scale = 2.0 ** -float(exposure)
    if op == "ev":
        return MID_GREY * 2.0 ** (-EV_STOPS - 0.5) * scale, MID_GREY * 2.0 ** (EV_STOPS + 0.5) * scale
    stops = np.arange(-60 * 64, 60 * 64 + 1) / 64.0
    grey = np.repeat((2.0 ** stops * scale)[:, None], 3, axis=1)
    codes = np.rint(tonemap_levels(grey, exposure, gamma, op)).min(axis=1)  # AgX: the darkest channel
    black = np.flatnonzero(codes <= 0)
    white = np.flatnonzero(codes >= 255)
    return (float(grey[black[-1], 0]) if black.size else None,
            float(grey[white[0], 0]) if white.size else None)  # fmt: skip


def tonemap_levels(
    hdr: np.ndarray, exposure: float = 0.0, gamma: float = 2.2, op: str = "gamma", levels: float = LDR_LEVELS
) -> np.ndarray:
    """Continuous LDR levels in [0, N], float64, same shape as ``hdr`` (..., 3)."""
    if gamma <= 0:
        raise ValueError(f"gamma must be > 0, got {gamma}")
    x = np.maximum(np.asarray(hdr, dtype=np.float64), 0.0) * 2.0 ** float(exposure)
    if op == "ev":  # display colours: no gamma
        return levels * false_colour(x)
    x = _curve(x, op)
    with np.errstate(over="ignore"):
        return np.clip(levels * np.power(x, 1.0 / gamma), 0.0, levels)


def tonemap_reference(hdr: np.ndarray, exposure: float = 0.0, gamma: float = 2.2, op: str = "gamma") -> np.ndarray:
    """8-bit codes ``uint8`` of :func:`tonemap_levels` (N = 255, rounded to nearest)."""
    return np.rint(tonemap_levels(hdr, exposure, gamma, op)).astype(np.uint8)
