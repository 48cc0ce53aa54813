"""Spherical-harmonic irradiance (Ramamoorthi & Hanrahan 2001).

The probe's radiance ``L`` is projected onto real spherical harmonics up to band ``order``
(``(order + 1)²`` coefficients; order 2 gives the famous nine), each band is multiplied by the
clamped-cosine kernel's coefficient ``Â_l`` (and optionally by a deringing window ``w_l``), and
the irradiance ``E(n) = Σ_lm Â_l w_l L_lm Y_lm(n)`` is evaluated wherever it is needed.

Basis (the one every function, file and shader in this project uses)
--------------------------------------------------------------------
Real, orthonormal (``∫ Y_lm Y_l'm' dω = δ``) spherical harmonics **without** the
Condon–Shortley phase, written as polynomials of the unit direction ``(x, y, z)`` in the
project's world axes (right-handed, +Y up, the default view looks along −Z; see DESIGN.md).
The polar axis of the polynomials is world ``z`` — only the coefficients change with that
choice, never the irradiance.  Coefficient ``k = l (l + 1) + m`` for ``m = −l … l``.  For
``order = 2``::

    k  (l, m)   Y_k(x, y, z)
    0  (0, 0)   0.282095                     = 1 / (2 √π)
    1  (1,-1)   0.488603 y                   = √(3 / 4π) y
    2  (1, 0)   0.488603 z
    3  (1, 1)   0.488603 x
    4  (2,-2)   1.092548 x y                 = √(15 / 4π) x y
    5  (2,-1)   1.092548 y z
    6  (2, 0)   0.315392 (3 z² − 1)          = √(5 / 16π) (3 z² − 1)
    7  (2, 1)   1.092548 x z
    8  (2, 2)   0.546274 (x² − y²)           = √(15 / 16π) (x² − y²)

Higher bands follow from ``Y_lm = √2 K_lm P_l^|m|(z) · {cos mφ, sin |m|φ}`` (``m > 0`` /
``m < 0``) with ``K_lm = √((2l+1)/4π · (l−|m|)!/(l+|m|)!)``, ``φ = atan2(y, x)`` and ``P``
without the ``(−1)^m`` factor, evaluated here as polynomials (no trigonometry).

Clamped cosine ``Â_l`` (Ramamoorthi & Hanrahan 2001, eq. 8–9): ``Â_0 = π``, ``Â_1 = 2π/3``,
``Â_2 = π/4``, ``Â_3 = 0``, ``Â_4 = −π/24`` … (zero for every odd ``l > 1``).

Negative irradiance
-------------------
A truncated series rings: a sun of power ``P`` alone gives ``E ≈ −0.04 P`` about 120° away
from it at order 2.  :func:`sh_irradiance_coeffs` offers windows (``"hann"``, ``"lanczos"``
and ``"dering"``, the weakest Hann window whose irradiance is non-negative on a dense set of
directions, after Sloan 2017); every map this package writes is additionally clamped at zero
(:func:`sh_irradiance_map`), and the JSON file tells the shader to do the same.

JSON coefficient file (``relightviewer-sh-irradiance``, version 1)
-----------------------------------------------------------------
Written by :func:`write_sh_json`, read by :func:`read_sh_json`::

    {
      "format": "relightviewer-sh-irradiance", "version": 1,
      "order": 2, "count": 9,
      "basis": "...",                       # the table above, as text
      "units": "irradiance E in probe radiance units times sr; outgoing diffuse radiance = albedo / pi * E",
      "window": "none", "window_weights": [1.0, 1.0, 1.0],   # w_l per band
      "clamp": "max(E, 0)",
      "min_irradiance": [r, g, b],          # smallest E of the series on ~5000 directions (< 0: rings)
      "irradiance": [[r, g, b], ...],       # count entries: E_k = Â_l w_l L_k
      "radiance":   [[r, g, b], ...],       # count entries: L_k, the plain projection
      "glsl": [[r, g, b], ...9],            # only for order <= 2: E_k times its basis constant
      "glsl_source": "vec3 sh9Irradiance(...) {...}",
      "source": {...}                       # free-form: input file, size, method
    }

``"glsl"`` holds the nine order-2 coefficients already multiplied by their basis constants, so
a shader evaluates ``E(n)`` with no constants of its own (:data:`GLSL_SH9_IRRADIANCE`)::

    uniform vec3 uSH9[9];   // json["glsl"], in order
    vec3 E = sh9Irradiance(normalize(n_world), uSH9);

References
----------
R. Ramamoorthi and P. Hanrahan, "An Efficient Representation for Irradiance Environment Maps",
SIGGRAPH 2001.  P.-P. Sloan, "Stupid Spherical Harmonics (SH) Tricks", GDC 2008.
P.-P. Sloan, "Deringing Spherical Harmonics", SIGGRAPH Asia 2017 technical briefs.
"""

from __future__ import annotations

import json
import math
from functools import cache, lru_cache
from pathlib import Path

import numpy as np

from relightviewer.diffuse.exact import _probe
from relightviewer.errors import FormatError, InputError
from relightviewer.probe.layouts import cube_directions
from relightviewer.validate import check_int, check_sh_coeffs

__all__ = [
    "sh_count",
    "sh_basis",
    "sh_project",
    "clamped_cosine_coeffs",
    "sh_window",
    "sh_irradiance_coeffs",
    "sh_evaluate",
    "sh_irradiance_map",
    "sh_min_value",
    "write_sh_json",
    "read_sh_json",
    "sh_json_dict",
    "GLSL_SH9_IRRADIANCE",
    "SH9_BASIS_CONSTANTS",
    "WINDOWS",
]

#: Window names accepted by :func:`sh_window` / :func:`sh_irradiance_coeffs`.
WINDOWS = ("none", "hann", "lanczos", "dering")

#: Basis constants of the nine order-2 functions (see the module table), in coefficient order.
SH9_BASIS_CONSTANTS = np.array(
    [
        0.5 / math.sqrt(math.pi),
        math.sqrt(3.0 / (4.0 * math.pi)),
        math.sqrt(3.0 / (4.0 * math.pi)),
        math.sqrt(3.0 / (4.0 * math.pi)),
        math.sqrt(15.0 / (4.0 * math.pi)),
        math.sqrt(15.0 / (4.0 * math.pi)),
        math.sqrt(5.0 / (16.0 * math.pi)),
        math.sqrt(15.0 / (4.0 * math.pi)),
        math.sqrt(15.0 / (16.0 * math.pi)),
    ]
)

#: GLSL for the JSON file's ``"glsl"`` coefficients (world-space unit normal in, E out, >= 0).
GLSL_SH9_IRRADIANCE = """\
// Irradiance from 9 order-2 SH coefficients written by `relightviewer probe diffuse --sh-out`
// (json["glsl"]: E_k times its basis constant).  n: unit world-space normal (+Y up).
// Outgoing diffuse radiance = albedo / pi * sh9Irradiance(n, c).
vec3 sh9Irradiance(vec3 n, vec3 c[9]) {
    vec3 e = c[0]
           + c[1] * n.y + c[2] * n.z + c[3] * n.x
           + c[4] * (n.x * n.y) + c[5] * (n.y * n.z) + c[6] * (3.0 * n.z * n.z - 1.0)
           + c[7] * (n.x * n.z) + c[8] * (n.x * n.x - n.y * n.y);
    return max(e, vec3(0.0));
}
"""

_JSON_FORMAT = "relightviewer-sh-irradiance"
_JSON_VERSION = 1
_BASIS_TEXT = (
    "real orthonormal spherical harmonics without the Condon-Shortley phase, index k = l(l+1)+m, "
    "polynomials of the unit world direction (x, y, z) (+Y up, default view along -Z, polar axis z): "
    "Y0=0.282095, Y1=0.488603*y, Y2=0.488603*z, Y3=0.488603*x, Y4=1.092548*x*y, Y5=1.092548*y*z, "
    "Y6=0.315392*(3*z*z-1), Y7=1.092548*x*z, Y8=0.546274*(x*x-y*y); higher bands "
    "Y_lm = sqrt(2) K_lm P_l^|m|(z) {cos m phi | sin |m| phi}, phi = atan2(y, x)"
)


def _check_order(order) -> int:
    """The SH order as an int in 0..16 (InputError otherwise); also used by the probe commands."""
    order = check_int(order, "SH order", low=0)
    if order > 16:
        raise InputError(f"SH order {order} is too high for irradiance (bands above 2 carry < 1 %); use <= 16")
    return int(order)


def sh_count(order: int) -> int:
    """Number of coefficients up to band ``order``: ``(order + 1)²``."""
    return (_check_order(order) + 1) ** 2


def _order_of_count(count: int) -> int:
    order = int(round(math.sqrt(count))) - 1
    if (order + 1) ** 2 != count:
        raise InputError(f"{count} SH coefficients is not a square number (1, 4, 9, 16, ...)")
    return order


@cache
def _k_lm(order: int) -> np.ndarray:
    """``K_lm`` for ``m >= 0``, shape ``(order + 1, order + 1)`` (zero where ``m > l``)."""
    k = np.zeros((order + 1, order + 1))
    for ll in range(order + 1):
        for m in range(ll + 1):
            k[ll, m] = math.sqrt((2 * ll + 1) / (4 * math.pi) * math.factorial(ll - m) / math.factorial(ll + m))
    return k


def _legendre_q(z: np.ndarray, order: int) -> dict[tuple[int, int], np.ndarray]:
    """``Q_l^m(z) = P_l^m(z) / (1 − z²)^{m/2}`` (no Condon–Shortley phase), a polynomial in ``z``."""
    q: dict[tuple[int, int], np.ndarray] = {}
    for m in range(order + 1):
        pmm = np.full_like(z, float(np.prod(np.arange(1, 2 * m, 2))) if m > 0 else 1.0)
        q[m, m] = pmm
        if m + 1 <= order:
            q[m + 1, m] = (2 * m + 1) * z * pmm
        for ll in range(m + 2, order + 1):
            q[ll, m] = ((2 * ll - 1) * z * q[ll - 1, m] - (ll + m - 1) * q[ll - 2, m]) / (ll - m)
    return q


def _azimuth_polys(x: np.ndarray, y: np.ndarray, order: int) -> tuple[list, list]:
    """``C_m = Re (x + i y)^m`` and ``S_m = Im (x + i y)^m`` for ``m = 0 … order``."""
    c, s = [np.ones_like(x)], [np.zeros_like(x)]
    for _ in range(order):
        c_prev, s_prev = c[-1], s[-1]
        c.append(x * c_prev - y * s_prev)
        s.append(x * s_prev + y * c_prev)
    return c, s


def sh_basis(directions: np.ndarray, order: int = 2) -> np.ndarray:
    """Real SH basis at unit ``directions``.

    Parameters
    ----------
    directions : (..., 3) array_like
        Unit vectors in world axes (not re-normalised).
    order : int
        Highest band ``l``.

    Returns
    -------
    (..., (order + 1)²) float64
        ``Y_k(d)`` in the order and normalisation of the module docstring.
    """
    order = _check_order(order)
    d = np.asarray(directions, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise InputError(f"directions must have shape (..., 3), got {d.shape}")
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    q = _legendre_q(z, order)
    c, s = _azimuth_polys(x, y, order)
    k = _k_lm(order)
    out = np.empty(d.shape[:-1] + ((order + 1) ** 2,))
    root2 = math.sqrt(2.0)
    for ll in range(order + 1):
        base = ll * (ll + 1)
        out[..., base] = k[ll, 0] * q[ll, 0]
        for m in range(1, ll + 1):
            out[..., base + m] = root2 * k[ll, m] * q[ll, m] * c[m]
            out[..., base - m] = root2 * k[ll, m] * q[ll, m] * s[m]
    return out


def _trig_columns(phi: np.ndarray, order: int) -> np.ndarray:
    """``T = {1, cos φ, sin φ, cos 2φ, sin 2φ, …}`` at ``phi``: ``(len(phi), 2·order + 1)``."""
    t = np.empty((phi.shape[0], 2 * order + 1))
    t[:, 0] = 1.0
    for m in range(1, order + 1):
        t[:, 2 * m - 1] = np.cos(m * phi)
        t[:, 2 * m] = np.sin(m * phi)
    return t


def _row_factors(theta: np.ndarray, order: int) -> np.ndarray:
    """``R (len(theta), K, 2·order + 1)`` with ``Y_k(θ, φ) = Σ_j R_kj(θ) T_j(φ)`` (lat-long φ).

    World direction: ``x = sinθ sin φ``, ``y = cosθ``, ``z = −sinθ cos φ``.  Every ``Y_k`` is a
    polynomial of degree ≤ order in (x, y, z), hence a trigonometric polynomial of degree ≤ order
    in φ at fixed θ; ``R`` is found exactly from ``2·order + 1`` equispaced azimuths.
    """
    n_t = 2 * order + 1
    phi_s = 2.0 * np.pi * np.arange(n_t) / n_t
    t_s = _trig_columns(phi_s, order)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    d = np.stack(
        [st * np.sin(phi_s)[None, :], np.broadcast_to(ct, (theta.shape[0], n_t)), -st * np.cos(phi_s)[None, :]],
        axis=-1,
    )
    y_s = sh_basis(d, order)  # (n, n_t, K):  y_s[h, s, k] = Σ_j R[h, k, j] t_s[s, j]
    return np.einsum("hsk,js->hkj", y_s, np.linalg.inv(t_s))


#: float64 values per band of per-node row factors in :func:`_projection_factors` (8 MB).
_FACTOR_VALUES = 1 << 20
#: float64 values of radiance per band of rows in :func:`_sh_project` (16 MB).
_BAND_VALUES = 1 << 21


@lru_cache(maxsize=16)
def _projection_factors(height: int, width: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Separable lat-long factors that integrate each pixel *exactly* as a constant patch.

    Returns ``R_int (H, K, n_t)`` = ``∫_{θ0}^{θ1} R(θ) sin θ dθ`` per row (Gauss–Legendre, exact to
    rounding for these smooth integrands) and ``T_int (W, n_t)`` = ``∫ T_j(φ) dφ`` over each
    column's azimuth interval, so ``L_k = Σ_y Σ_x L[y, x] R_int[y, k, :] · T_int[x, :]`` is the
    projection of the piecewise-constant image (a constant probe projects exactly, even 2×1).
    """
    nodes, weights = np.polynomial.legendre.leggauss(max(8, 2 * order + 6))
    edges = np.pi * np.arange(height + 1) / height
    half = 0.5 * (edges[1:] - edges[:-1])
    mid = 0.5 * (edges[1:] + edges[:-1])
    k, n_t = (order + 1) ** 2, 2 * order + 1
    r_int = np.empty((height, k, n_t))
    # rows in bands: the per-node factors are (H, nodes, K, n_t) float64, 200 MB each for an
    # 8192-row probe at order 4; a band of them is a few MB and the result the same
    step = max(1, _FACTOR_VALUES // (nodes.size * k * n_t))
    for y0 in range(0, height, step):
        y1 = min(height, y0 + step)
        theta = (mid[y0:y1, None] + half[y0:y1, None] * nodes[None, :]).ravel()  # (h·n,)
        r = _row_factors(theta, order).reshape(y1 - y0, nodes.size, k, n_t)
        wq = (weights[None, :] * half[y0:y1, None]) * np.sin(theta).reshape(y1 - y0, nodes.size)
        r_int[y0:y1] = np.einsum("hn,hnkj->hkj", wq, r)
    phi_c = 2.0 * np.pi * ((np.arange(width) + 0.5) / width - 0.5)
    dphi = 2.0 * np.pi / width
    m = np.concatenate([[0], np.repeat(np.arange(1, order + 1), 2)])
    t_int = _trig_columns(phi_c, order) * (dphi * np.sinc(m / width))[None, :]
    return r_int, t_int


@lru_cache(maxsize=16)
def _evaluation_factors(height: int, width: int, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Point-sample factors at lat-long pixel centres: ``R (H, K, n_t)``, ``T (W, n_t)``."""
    theta = np.pi * (np.arange(height) + 0.5) / height
    phi = 2.0 * np.pi * ((np.arange(width) + 0.5) / width - 0.5)
    return _row_factors(theta, order), _trig_columns(phi, order)


def sh_project(latlong: np.ndarray, order: int = 2, *, rows_per_chunk: int | None = None,
               finite: str = "raise") -> np.ndarray:
    """Project a lat-long radiance map onto real SH: ``L_k = Σ_i L(ω_i) Y_k(ω_i) Δω_i``.

    Each pixel is integrated exactly as a patch of constant radiance (not sampled at its centre),
    so a constant probe projects exactly at any size, 2×1 included; float64 accumulation; the
    azimuthal sums are separable, so a 4096×2048 probe costs well under 1 s.

    Parameters
    ----------
    latlong : (H, W, 3) array_like
        Radiance, lat-long layout of DESIGN.md (any ``W``; 2:1 is usual).
    order : int
        Highest band (default 2: nine coefficients).
    finite : {"raise", "repair", "allow"}
        NaN/inf policy for ``latlong`` (:mod:`relightviewer.validate`; ``"allow"`` when the
        caller has checked it).

    Returns
    -------
    ((order + 1)², 3) float64
        Radiance coefficients ``L_k`` (``∫ L Y_k dω``, radiance units) in the
        real, orthonormal SH without Condon–Shortley phase, index ``k = l (l + 1) + m``, as
        polynomials of the world direction with polar axis ``z`` (table in the module docstring).
        A constant probe ``L = c`` gives ``L_0 = 2 √π c`` and zero elsewhere.
    """
    order = _check_order(order)
    return _sh_project(_probe(latlong, finite), order, rows_per_chunk=rows_per_chunk)


def _sh_project(arr: np.ndarray, order: int = 2, *, rows_per_chunk: int | None = None) -> np.ndarray:
    """:func:`sh_project` of a checked probe ``arr`` (no validation of the array); bands of
    ``rows_per_chunk`` rows (default: about 16 MB of float64 radiance a band)."""
    order = _check_order(order)
    height, width = arr.shape[:2]
    if rows_per_chunk is None:
        rows_per_chunk = max(1, _BAND_VALUES // (3 * width))
    r_int, t_int = _projection_factors(height, width, order)
    coeffs = np.zeros(((order + 1) ** 2, 3))
    for y0 in range(0, height, rows_per_chunk):
        y1 = min(height, y0 + rows_per_chunk)
        block = np.asarray(arr[y0:y1], dtype=np.float64)  # (h, W, 3)
        a = np.matmul(block.transpose(0, 2, 1), t_int)  # (h, 3, n_t): Σ_x L ∫ T_j dφ
        coeffs += np.einsum("hkj,hcj->kc", r_int[y0:y1], a)
    return coeffs


def clamped_cosine_coeffs(order: int) -> np.ndarray:
    """``Â_l`` for ``l = 0 … order``: the clamped cosine ``max(0, cos θ)``'s SH convolution weights.

    ``E_lm = Â_l L_lm`` (Ramamoorthi & Hanrahan 2001, eq. 8–9): ``π, 2π/3, π/4, 0, −π/24, 0, π/64 …``.
    """
    order = _check_order(order)
    a = np.zeros(order + 1)
    for ll in range(order + 1):
        if ll == 0:
            a[ll] = math.pi
        elif ll == 1:
            a[ll] = 2.0 * math.pi / 3.0
        elif ll % 2 == 0:
            h = ll // 2
            a[ll] = (
                2.0
                * math.pi
                * (-1.0) ** (h - 1)
                / ((ll + 2) * (ll - 1))
                * math.factorial(ll)
                / (2.0**ll * math.factorial(h) ** 2)
            )
    return a


def _band_of_k(order: int) -> np.ndarray:
    return np.repeat(np.arange(order + 1), 2 * np.arange(order + 1) + 1)


def _hann(order: int, width: float) -> np.ndarray:
    ll = np.arange(order + 1, dtype=np.float64)
    w = 0.5 * (1.0 + np.cos(np.pi * ll / width))
    w[ll >= width] = 0.0
    return w


def sh_window(order: int, window: str | None = "hann") -> np.ndarray:
    """Per-band window weights ``w_l``, shape ``(order + 1,)``.

    ``"none"``/``None``: all ones.  ``"hann"``: ``½ (1 + cos(π l / (order + 1)))``.
    ``"lanczos"``: ``sinc(l / (order + 1))``.  (``"dering"`` depends on the coefficients: see
    :func:`sh_irradiance_coeffs`.)
    """
    order = _check_order(order)
    name = "none" if window is None else str(window).lower()
    ll = np.arange(order + 1, dtype=np.float64)
    if name == "none":
        return np.ones(order + 1)
    if name == "hann":
        return _hann(order, order + 1.0)
    if name == "lanczos":
        return np.sinc(ll / (order + 1.0))
    if name == "dering":
        raise InputError("the 'dering' window depends on the coefficients; use sh_irradiance_coeffs(..., 'dering')")
    raise InputError(f"unknown SH window {window!r}; choose one of {', '.join(WINDOWS)}")


@lru_cache(maxsize=8)
def _test_basis(order: int) -> np.ndarray:
    """Basis on ~5000 near-uniform (Fibonacci) directions, for the non-negativity checks."""
    n = 4999
    i = np.arange(n) + 0.5
    zz = 1.0 - 2.0 * i / n
    rr = np.sqrt(np.maximum(0.0, 1.0 - zz * zz))
    ph = np.pi * (1.0 + 5.0**0.5) * i
    d = np.stack([rr * np.cos(ph), rr * np.sin(ph), zz], axis=-1)
    return sh_basis(d, order)


def sh_min_value(coeffs: np.ndarray) -> np.ndarray:
    """Smallest value per channel of the SH series ``coeffs`` on ~5000 directions, ``(3,)``."""
    c = np.asarray(coeffs, dtype=np.float64)
    order = _order_of_count(c.shape[0])
    return (_test_basis(order) @ c).min(axis=0)


def sh_irradiance_coeffs(coeffs: np.ndarray, window: str | np.ndarray | None = None) -> np.ndarray:
    """Convolve radiance coefficients with the clamped cosine: ``E_k = Â_l w_l L_k``.

    Parameters
    ----------
    coeffs : (K, 3) array_like
        Radiance coefficients from :func:`sh_project` (``K = (order + 1)²``).
    window : None, str or (order + 1,) array_like
        ``None``/``"none"`` (exact truncated series), ``"hann"``, ``"lanczos"`` (fixed windows of
        width ``order + 1``), ``"dering"`` (the widest Hann window — the least blur — whose
        irradiance is ≥ 0 on ~5000 directions, found by bisection; ``"none"`` when the plain
        series is already non-negative), or explicit per-band weights.

    Returns
    -------
    (K, 3) float64
        Irradiance coefficients: ``E(n) = Σ_k E_k Y_k(n)``.  A constant radiance ``c`` gives
        ``E_0 = 2 π^{3/2} c``, i.e. ``E = π c`` everywhere.
    """
    c = check_sh_coeffs(coeffs)
    order = _order_of_count(c.shape[0])
    return c * (clamped_cosine_coeffs(order) * _window_weights(c, window))[_band_of_k(order)][:, None]


def _window_weights(coeffs: np.ndarray, window) -> np.ndarray:
    order = _order_of_count(coeffs.shape[0])
    if window is not None and not isinstance(window, str):
        w = np.asarray(window, dtype=np.float64)
        if w.shape != (order + 1,):
            raise InputError(f"window weights must have shape ({order + 1},) for order {order}, got {w.shape}")
        return w
    if window is not None and window.lower() == "dering":
        return _dering_weights(coeffs)
    return sh_window(order, window)


def _dering_weights(coeffs: np.ndarray) -> np.ndarray:
    """Weakest Hann window (largest width) with a non-negative irradiance series."""
    order = _order_of_count(coeffs.shape[0])
    a = clamped_cosine_coeffs(order)
    band = _band_of_k(order)
    basis = _test_basis(order)

    def ok(w: np.ndarray) -> bool:
        e = basis @ (coeffs * (a * w)[band][:, None])
        return bool(np.all(e.min(axis=0) >= -1e-12 * max(1.0, abs(float(coeffs[0].max())))))

    if ok(np.ones(order + 1)):
        return np.ones(order + 1)
    # Width 1 keeps only band 0 (always >= 0 for a non-negative probe).  Bisect the width in log space.
    lo, hi = 1.0, 1e4  # ok(lo) holds, ok(hi) ≈ ok(no window) fails
    if not ok(_hann(order, lo)):
        return _hann(order, lo)  # negative mean radiance in some channel: nothing helps, clamp later
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        if ok(_hann(order, mid)):
            lo = mid
        else:
            hi = mid
        if hi / lo < 1.0 + 1e-4:
            break
    return _hann(order, lo)


def sh_evaluate(coeffs: np.ndarray, directions: np.ndarray, *, chunk: int = 1 << 16) -> np.ndarray:
    """Evaluate an SH series at ``directions``.

    Parameters
    ----------
    coeffs : (K, 3) array_like
        Coefficients (radiance from :func:`sh_project` or irradiance from
        :func:`sh_irradiance_coeffs`).
    directions : (..., 3) array_like
        Unit vectors, world axes.

    Returns
    -------
    (..., 3) float64
        ``Σ_k c_k Y_k(d)`` — *not* clamped (use :func:`sh_irradiance_map` for output maps).
    """
    c = check_sh_coeffs(coeffs)
    order = _order_of_count(c.shape[0])
    d = np.asarray(directions, dtype=np.float64)
    flat = d.reshape(-1, 3)
    out = np.empty((flat.shape[0], 3))
    for i in range(0, flat.shape[0], chunk):
        out[i : i + chunk] = sh_basis(flat[i : i + chunk], order) @ c
    return out.reshape(d.shape[:-1] + (3,))


def sh_irradiance_map(
    irradiance_coeffs: np.ndarray, layout: str = "latlong", size: int = 64
) -> np.ndarray:
    """Irradiance map from irradiance coefficients, clamped at zero, float32.

    Parameters
    ----------
    irradiance_coeffs : (K, 3) array_like
        From :func:`sh_irradiance_coeffs`.
    layout : {"latlong", "cube"}
        ``"latlong"`` gives ``(size, 2·size, 3)``, ``"cube"`` gives ``(6, size, size, 3)``.
    size : int
        Lat-long height or cube face edge.
    """
    c = check_sh_coeffs(irradiance_coeffs, "SH irradiance coefficients")
    order = _order_of_count(c.shape[0])
    size = check_int(size, "output size", low=1)
    if layout == "latlong":
        r, t_cols = _evaluation_factors(size, 2 * size, order)
        rows = np.einsum("hkj,kc->hjc", r, c)  # (H, n_t, 3)
        e = np.einsum("hjc,wj->hwc", rows, t_cols)
    elif layout == "cube":
        e = sh_evaluate(c, cube_directions(size))
    else:
        raise InputError(f"SH irradiance maps are made as 'latlong' or 'cube', not {layout!r}")
    return np.maximum(e, 0.0).astype(np.float32)


def sh_json_dict(radiance_coeffs: np.ndarray, window=None, source: dict | None = None) -> dict:
    """The JSON document of the module docstring for radiance coefficients ``(K, 3)``."""
    lc = check_sh_coeffs(radiance_coeffs, "SH radiance coefficients")
    order = _order_of_count(lc.shape[0])
    w = _window_weights(lc, window)
    ec = sh_irradiance_coeffs(lc, w)
    if window is None:
        name = "none"
    elif isinstance(window, str):
        name = window.lower()
    else:
        name = "custom"
    doc = {
        "format": _JSON_FORMAT,
        "version": _JSON_VERSION,
        "order": order,
        "count": int(lc.shape[0]),
        "basis": _BASIS_TEXT,
        "units": (
            "irradiance E in probe radiance units times sr (radiance 1 everywhere gives E = pi); "
            "outgoing diffuse radiance = albedo / pi * E"
        ),
        "window": name,
        "window_weights": [float(v) for v in w],
        "clamp": "max(E, 0)",
        "min_irradiance": [float(v) for v in sh_min_value(ec)],
        "irradiance": ec.tolist(),
        "radiance": lc.tolist(),
    }
    if order <= 2:
        padded = np.zeros((9, 3))
        padded[: ec.shape[0]] = ec
        doc["glsl"] = (padded * SH9_BASIS_CONSTANTS[:, None]).tolist()
        doc["glsl_source"] = GLSL_SH9_IRRADIANCE
    doc["source"] = dict(source or {})
    return doc


def write_sh_json(path, radiance_coeffs: np.ndarray, window=None, source: dict | None = None) -> dict:
    """Write the coefficient file (format in the module docstring) atomically; returns the document."""
    from relightviewer.imageio import atomic_write_bytes

    doc = sh_json_dict(radiance_coeffs, window, source)
    atomic_write_bytes(Path(path), (json.dumps(doc, indent=1) + "\n").encode("utf-8"))
    return doc


def read_sh_json(path) -> dict:
    """Read a coefficient file; ``"irradiance"``/``"radiance"`` (and ``"glsl"``) become ``(K, 3)`` arrays."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise InputError(f"{path}: no such file") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{path}: not a readable JSON file ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != _JSON_FORMAT:
        raise FormatError(f"{path}: not a relightviewer SH coefficient file (format != {_JSON_FORMAT!r})")
    if doc.get("version") != _JSON_VERSION:
        raise FormatError(f"{path}: unsupported SH file version {doc.get('version')!r} (this reader knows 1)")
    try:
        for key in ("irradiance", "radiance", "glsl"):
            if key in doc:
                arr = np.asarray(doc[key], dtype=np.float64)
                if arr.ndim != 2 or arr.shape[1] != 3:
                    raise ValueError(f"{key!r} must be a list of [r, g, b]")
                doc[key] = arr
        _order_of_count(doc["irradiance"].shape[0])
    except (KeyError, ValueError, InputError) as exc:
        raise FormatError(f"{path}: malformed SH coefficient file ({exc})") from exc
    return doc
