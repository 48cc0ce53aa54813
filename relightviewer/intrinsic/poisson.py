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

__all__ = [
    "divergence",
    "apply_laplacian",
    "solve_neumann_poisson",
    "integrate_gradients",
]


def _check_shapes(gx: np.ndarray, gy: np.ndarray) -> tuple[int, int]:
    if gx.ndim != 2 or gy.ndim != 2:
        raise ValueError(f"gx and gy must be 2-D, got {gx.shape} and {gy.shape}")
    h, w1 = gx.shape
    h1, w = gy.shape
    if h1 != h - 1 or w1 != w - 1:
        raise ValueError(f"gx must be (H, W-1) and gy (H-1, W); got {gx.shape} and {gy.shape}")
    return h, w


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
    h, w = _check_shapes(gx, gy)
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
    r = np.asarray(r, dtype=np.float64)
    dx = np.diff(r, axis=1)
    dy = np.diff(r, axis=0)
    if weights_x is not None:
        dx *= weights_x
    if weights_y is not None:
        dy *= weights_y
    return divergence(dx, dy)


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
    gx = np.asarray(gx, dtype=np.float64)
    gy = np.asarray(gy, dtype=np.float64)
    _check_shapes(gx, gy)
    if weights_x is None and weights_y is None:
        return solve_neumann_poisson(divergence(gx, gy), workers=workers)
    wx = np.ones_like(gx) if weights_x is None else np.asarray(weights_x, dtype=np.float64)
    wy = np.ones_like(gy) if weights_y is None else np.asarray(weights_y, dtype=np.float64)
    if wx.shape != gx.shape or wy.shape != gy.shape:
        raise ValueError("weights must have the shapes of gx and gy")
    if np.any(wx < 0) or np.any(wy < 0):
        raise ValueError("weights must be non-negative")
    b = divergence(wx * gx, wy * gy)
    b -= b.mean()
    bnorm = float(np.linalg.norm(b))
    x = solve_neumann_poisson(divergence(gx, gy), workers=workers)
    if bnorm == 0.0:
        return np.zeros_like(b)
    r = b - apply_laplacian(x, wx, wy)
    r -= r.mean()
    # Preconditioner in float32: half the transform time, and CG only needs an approximate inverse.
    z = solve_neumann_poisson(r, workers=workers, dtype=np.float32)
    p = z.copy()
    rz = float(np.vdot(r, z))
    for _ in range(max_iter):
        if float(np.linalg.norm(r)) <= tol * bnorm:
            break
        ap = apply_laplacian(p, wx, wy)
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
