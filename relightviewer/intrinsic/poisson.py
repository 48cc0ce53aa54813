"""Least-squares integration of a gradient field: the Poisson problem behind Weiss (2001).

Given target forward differences ``gx[i, j] ≈ r[i, j+1] − r[i, j]`` and ``gy[i, j] ≈ r[i+1, j] −
r[i, j]`` on an ``(H, W)`` grid, the pseudo-inverse of the two difference operators gives the
``r`` that minimises

    Σ (r[i, j+1] − r[i, j] − gx[i, j])² + Σ (r[i+1, j] − r[i, j] − gy[i, j])²

with zero mean.  Its normal equations ``Dxᵀ Dx + Dyᵀ Dy`` form the 5-point Laplacian with
*Neumann* (reflecting) boundaries, which the type-II discrete cosine transform diagonalises
exactly, so :func:`integrate_gradients` solves the problem in ``O(HW log HW)`` with no wrap-around
(an FFT solver assumes a periodic image and bleeds one border into the opposite one).

Edges without data (:func:`integrate_gradients` with ``weights_x``/``weights_y``) turn the problem
into a weighted least squares, solved by conjugate gradients preconditioned with the same DCT
solver (a few tens of DCT pairs).

References
----------
.. [1] Y. Weiss, "Deriving intrinsic images from image sequences", ICCV 2001 (the
   pseudo-inverse reconstruction of the median derivative images).
.. [2] T. Simchony, R. Chellappa, M. Shao, "Direct analytical methods for solving Poisson
   equations in computer vision problems", IEEE PAMI 12(5), 1990 (DCT solver, Neumann boundaries).
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.validate import check_array

__all__ = [
    "divergence",
    "apply_laplacian",
    "solve_neumann_poisson",
    "integrate_gradients",
]


def _gradients(gx, gy) -> tuple[np.ndarray, np.ndarray]:
    """``gx (H, W-1)`` and ``gy (H-1, W)`` as float64, checked once (shapes, dtype, NaN/inf).

    Raises ShapeMismatchError (a ``ValueError``) for shapes that do not fit one grid, InputError
    for values that are not finite real numbers (:mod:`relightviewer.validate`).
    """
    gx = check_array(gx, "gx", ndim=2, dtype=np.float64, allow_empty=True)
    gy = check_array(gy, "gy", ndim=2, dtype=np.float64, allow_empty=True)
    h, w1 = gx.shape
    h1, w = gy.shape
    if h1 != h - 1 or w1 != w - 1:
        raise ShapeMismatchError(f"gx must be (H, W-1) and gy (H-1, W); got {gx.shape} and {gy.shape}")
    return gx, gy


def _weights(weights, shape: tuple[int, int], name: str) -> np.ndarray:
    """Non-negative finite edge weights of ``shape`` (ones when None), float64."""
    if weights is None:
        return np.ones(shape)
    wt = check_array(weights, name, ndim=2, dtype=np.float64, allow_empty=True)
    if wt.shape != tuple(shape):
        raise ShapeMismatchError(f"{name} must have the shape of the gradients, {tuple(shape)}; got {wt.shape}")
    if np.any(wt < 0):
        raise InputError(f"{name} must be non-negative")
    return wt


def divergence(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """``Dxᵀ gx + Dyᵀ gy``: the right-hand side of the normal equations.

    Parameters
    ----------
    gx : (H, W-1) array
        Horizontal forward differences.
    gy : (H-1, W) array
        Vertical forward differences.

    Returns
    -------
    (H, W) float64
        Note the sign: this is minus the usual backward-difference divergence, so that
        ``apply_laplacian(r) == divergence(Dx r, Dy r)``.
    """
    return _divergence(*_gradients(gx, gy))


def _divergence(gx: np.ndarray, gy: np.ndarray) -> np.ndarray:
    """:func:`divergence` of checked gradients (no validation: the CG loop calls it)."""
    h, w = gx.shape[0], gy.shape[1]
    out = np.zeros((h, w), dtype=np.float64)
    if w > 1:
        out[:, :-1] -= gx
        out[:, 1:] += gx
    if h > 1:
        out[:-1, :] -= gy
        out[1:, :] += gy
    return out


def apply_laplacian(r: np.ndarray, weights_x: np.ndarray | None = None, weights_y: np.ndarray | None = None):
    """``Dxᵀ Wx Dx r + Dyᵀ Wy Dy r`` (the positive semi-definite Neumann Laplacian when unweighted).

    Parameters
    ----------
    r : (H, W) array
    weights_x : (H, W-1) array, optional
    weights_y : (H-1, W) array, optional

    Returns
    -------
    (H, W) float64
    """
    r = check_array(r, "r", ndim=2, dtype=np.float64)
    h, w = r.shape
    wx = None if weights_x is None else _weights(weights_x, (h, w - 1), "weights_x")
    wy = None if weights_y is None else _weights(weights_y, (h - 1, w), "weights_y")
    return _apply_laplacian(r, wx, wy)


def _apply_laplacian(r: np.ndarray, weights_x: np.ndarray | None = None, weights_y: np.ndarray | None = None):
    """:func:`apply_laplacian` of checked arrays (no validation: the CG loop calls it)."""
    dx = np.diff(r, axis=1)
    dy = np.diff(r, axis=0)
    if weights_x is not None:
        dx *= weights_x
    if weights_y is not None:
        dy *= weights_y
    return _divergence(dx, dy)


_EIG_CACHE: dict[tuple[int, int, str], np.ndarray] = {}


def _eigenvalues(h: int, w: int, dtype=np.float64) -> np.ndarray:
    """Eigenvalues of the Neumann Laplacian in the DCT-II basis, with the constant mode set to 1."""
    key = (h, w, np.dtype(dtype).str)
    lam = _EIG_CACHE.get(key)
    if lam is None:
        ly = 2.0 - 2.0 * np.cos(np.pi * np.arange(h) / h)
        lx = 2.0 - 2.0 * np.cos(np.pi * np.arange(w) / w)
        lam = ly[:, None] + lx[None, :]
        lam[0, 0] = 1.0  # the constant mode: zero-mean solution (handled by the caller)
        lam = lam.astype(dtype)
        if len(_EIG_CACHE) > 8:
            _EIG_CACHE.clear()
        _EIG_CACHE[key] = lam
    return lam


def solve_neumann_poisson(rhs: np.ndarray, workers: int | None = None, dtype=np.float64) -> np.ndarray:
    """Zero-mean solution of ``L r = rhs`` for the 5-point Neumann Laplacian ``L``.

    ``rhs`` is projected onto zero mean first (the consistent part); the solve is exact up to
    floating-point rounding, in two DCT-IIs.

    Parameters
    ----------
    rhs : (H, W) array
    workers : int, optional
        Threads for ``scipy.fft`` (default: all cores).
    dtype : numpy dtype
        Precision of the transforms (float32 halves the time; used inside the preconditioner).

    Returns
    -------
    (H, W) float64, zero mean
    """
    rhs = np.asarray(rhs, dtype=dtype)
    h, w = rhs.shape
    workers = -1 if workers is None else workers
    coeffs = scipy.fft.dctn(rhs, type=2, norm="ortho", workers=workers)
    coeffs /= _eigenvalues(h, w, coeffs.dtype)
    coeffs[0, 0] = 0.0
    out = scipy.fft.idctn(coeffs, type=2, norm="ortho", workers=workers, overwrite_x=True)
    return out.astype(np.float64, copy=False)


def integrate_gradients(
    gx: np.ndarray,
    gy: np.ndarray,
    weights_x: np.ndarray | None = None,
    weights_y: np.ndarray | None = None,
    *,
    tol: float = 1e-5,
    max_iter: int = 200,
    workers: int | None = None,
) -> np.ndarray:
    """Zero-mean least-squares ``r`` whose forward differences best match ``(gx, gy)``.

    Parameters
    ----------
    gx : (H, W-1) array
        Target horizontal differences ``r[:, 1:] − r[:, :-1]``.
    gy : (H-1, W) array
        Target vertical differences ``r[1:, :] − r[:-1, :]``.
    weights_x, weights_y : arrays of the same shapes, optional
        Non-negative weights of each difference equation.  Without them the problem is solved
        directly by the DCT; with them by conjugate gradients preconditioned with the DCT solver
        (in float32; starting from the unweighted solution), to a relative residual of ``tol``.
    tol : float
        Relative residual ``‖b − A r‖ / ‖b‖`` at which the weighted solve stops.
    max_iter : int
        Iteration cap of the weighted solve.
    workers : int, optional
        Threads for ``scipy.fft``.

    Returns
    -------
    (H, W) float64
        Zero mean over the grid (the constant is not determined by gradients).

    Notes
    -----
    The unweighted solution is the pseudo-inverse of Weiss (2001).  A pixel whose every edge
    has weight zero is not determined at all; give such edges a small positive weight (the
    Weiss estimator uses ``1e-4`` and a zero target, i.e. a membrane fill).
    """
    gx, gy = _gradients(gx, gy)
    if weights_x is None and weights_y is None:
        return solve_neumann_poisson(_divergence(gx, gy), workers=workers)
    wx = _weights(weights_x, gx.shape, "weights_x")
    wy = _weights(weights_y, gy.shape, "weights_y")
    b = _divergence(wx * gx, wy * gy)
    b -= b.mean()
    bnorm = float(np.linalg.norm(b))
    x = solve_neumann_poisson(_divergence(gx, gy), workers=workers)
    if bnorm == 0.0:
        return np.zeros_like(b)
    r = b - _apply_laplacian(x, wx, wy)
    r -= r.mean()
    # Preconditioner in float32: half the transform time, and CG only needs an approximate inverse.
    z = solve_neumann_poisson(r, workers=workers, dtype=np.float32)
    p = z.copy()
    rz = float(np.vdot(r, z))
    for _ in range(max_iter):
        if float(np.linalg.norm(r)) <= tol * bnorm:
            break
        ap = _apply_laplacian(p, wx, wy)
        pap = float(np.vdot(p, ap))
        if pap <= 0.0:
            break
        alpha = rz / pap
        x += alpha * p
        r -= alpha * ap
        z = solve_neumann_poisson(r, workers=workers, dtype=np.float32)
        rz_new = float(np.vdot(r, z))
        p *= rz_new / rz
        p += z
        rz = rz_new
    x -= x.mean()
    return x
