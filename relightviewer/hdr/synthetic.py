"""Bracketed stacks with a known answer: a radiance map seen through a known camera.

A synthetic camera maps exposure ``X = E · Δt · gain_c`` (relative units; ``X = 1`` is "nominal
white") through a response ``f`` to ``[0, 1]``, adds sensor noise *before* the response (shot
noise ``σ² = shot² · X`` plus read noise ``read²``), and quantises to 8 or 16 bit.  The true log
response at code ``z`` is ``ln f⁻¹(z / top)`` (codes 0 and top: a quarter code inside the range),
so a merge with :func:`true_response` is the floor that quantisation and noise leave.

Curves (:data:`CURVES`):

- ``"gamma"``: ``f(x) = x^(1/2.2)``, clipped at 1;
- ``"s-curve"``: smoothstep of the gamma curve (crushed shadows and highlights);
- ``"film"``: ``f(x) = x^0.7 / (x^0.7 + 0.3)``, a film-like toe and a shoulder that never clips.

Used by the tests, the benchmark and the default-scene builder (:func:`write_stack`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError
from relightviewer.hdr.response import ResponseCurve
from relightviewer.validate import check_image

__all__ = [
    "CURVES",
    "camera_response",
    "inverse_response",
    "true_response",
    "bracket_times",
    "make_stack",
    "SyntheticStack",
    "write_stack",
]


def _gamma(x):
    return np.clip(x, 0.0, 1.0) ** (1 / 2.2)


def _gamma_inv(y):
    return np.clip(y, 0.0, 1.0) ** 2.2


def _s(x):
    y = _gamma(x)
    return y * y * (3.0 - 2.0 * y)


_S_TABLE_Y = np.linspace(0.0, 1.0, 20001)
_S_TABLE_F = _S_TABLE_Y * _S_TABLE_Y * (3.0 - 2.0 * _S_TABLE_Y)


def _s_inv(v):
    y = np.interp(np.clip(v, 0.0, 1.0), _S_TABLE_F, _S_TABLE_Y)
    return y**2.2


_FILM_G, _FILM_K = 0.7, 0.3


def _film(x):
    xg = np.maximum(x, 0.0) ** _FILM_G
    return xg / (xg + _FILM_K)


def _film_inv(v):
    v = np.clip(v, 0.0, 1.0 - 1e-12)
    return (_FILM_K * v / (1.0 - v)) ** (1.0 / _FILM_G)


#: name → (f, f⁻¹), vectorised over float64 arrays.
CURVES = {"gamma": (_gamma, _gamma_inv), "s-curve": (_s, _s_inv), "film": (_film, _film_inv)}


def _curve(name: str):
    try:
        return CURVES[name]
    except KeyError:
        raise InputError(f"unknown synthetic response {name!r}; choose one of {', '.join(CURVES)}") from None


def camera_response(name: str, x: np.ndarray) -> np.ndarray:
    """``f(x)`` of a named curve: exposure (≥ 0) → normalised code in [0, 1]."""
    return _curve(name)[0](np.asarray(x, dtype=np.float64))


def inverse_response(name: str, y: np.ndarray) -> np.ndarray:
    """``f⁻¹(y)``: normalised code → exposure."""
    return _curve(name)[1](np.asarray(y, dtype=np.float64))


def true_response(name: str, bit_depth: int = 8) -> ResponseCurve:
    """The exact log response ``g(z) = ln f⁻¹(z/top)`` at every code, as a :class:`ResponseCurve`."""
    top = 2**bit_depth - 1
    z = np.arange(top + 1, dtype=np.float64)
    zz = np.clip(z, 0.25, top - 0.25)
    g = np.log(inverse_response(name, zz / top))
    return ResponseCurve(z, np.repeat(g[:, None], 3, axis=1), bit_depth, f"synthetic:{name}")


def bracket_times(radiance: np.ndarray, n_exposures: int, stops: float = 1.0, key: float = 0.18) -> np.ndarray:
    """Times (longest first) spaced ``stops`` apart whose middle exposure puts the median at ``key``."""
    lum = np.asarray(radiance, dtype=np.float64).mean(axis=-1)
    med = float(np.median(lum[lum > 0])) if np.any(lum > 0) else 1.0
    t_mid = key / med
    k = np.arange(n_exposures)[::-1] - (n_exposures - 1) / 2.0
    return t_mid * 2.0 ** (stops * k)


@dataclass
class SyntheticStack:
    """codes : list of P (H, W, 3) uint8/uint16; times : (P,) s; radiance : (H, W, 3) float64 truth
    (including channel gains); curve : name; true : the exact :class:`ResponseCurve`."""

    codes: list
    times: np.ndarray
    radiance: np.ndarray
    curve: str
    true: ResponseCurve


def make_stack(
    radiance: np.ndarray,
    times,
    curve: str = "gamma",
    shot_noise: float = 0.01,
    read_noise: float = 0.002,
    bit_depth: int = 8,
    gains=(1.0, 1.0, 1.0),
    seed: int = 0,
) -> SyntheticStack:
    """Photograph ``radiance`` with a synthetic camera.

    Parameters
    ----------
    radiance : (H, W, 3) relative radiance ≥ 0
    times : (P,) seconds
    curve : a name in :data:`CURVES`
    shot_noise, read_noise : noise standard deviations at ``X = 1`` (shot scales with ``√X``)
    bit_depth : 8 or 16
    gains : per-channel sensor gains (a colour cast the balance has to remove)
    seed : random seed

    Returns
    -------
    SyntheticStack
    """
    f = _curve(curve)[0]
    rad = check_image(radiance, "radiance", dtype=np.float64)
    if np.any(rad < 0):
        raise InputError("radiance must be non-negative")
    if bit_depth not in (8, 16):
        raise InputError(f"bit depth must be 8 or 16, got {bit_depth}")
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    rng = np.random.default_rng(seed)
    top = 2**bit_depth - 1
    dtype = np.uint8 if bit_depth == 8 else np.uint16
    scene = rad * np.asarray(gains, dtype=np.float64)[None, None, :]
    codes = []
    for tj in t:
        x = scene * tj
        if shot_noise or read_noise:
            sigma = np.sqrt(shot_noise**2 * x + read_noise**2)
            x = np.maximum(x + sigma * rng.standard_normal(x.shape), 0.0)
        codes.append(np.clip(np.rint(f(x) * top), 0, top).astype(dtype))
    return SyntheticStack(codes, t, scene, curve, true_response(curve, bit_depth))


def write_stack(folder, stack: SyntheticStack, prefix: str = "exposure") -> list[Path]:
    """Write the exposures as PNG files plus ``image_list.txt`` (``name seconds``) into ``folder``.

    Returns the image paths (longest exposure first as in the list).
    """
    from relightviewer.hdr.times import _format_time
    from relightviewer.imageio import atomic_write_bytes, write_image

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder")
    paths = []
    lines = ["# Filename  exposure(seconds)  1/shutter_speed"]
    for k, (c, tj) in enumerate(zip(stack.codes, stack.times)):
        p = folder / f"{prefix}_{k:02d}.png"
        write_image(p, c, bit_depth=16 if c.dtype == np.uint16 else 8)
        paths.append(p)
        lines.append(f"{p.name} {_format_time(tj)} {1.0 / tj:.10g}")
    atomic_write_bytes(folder / "image_list.txt", ("\n".join(lines) + "\n").encode("ascii"))
    return paths
