"""Weighting functions over the code range of an LDR camera.

Every function returns a ``(n_codes,) float64`` array with the maximum 1 and **zero weight at
both ends of the code range** (code 0 is clipped black, code ``n_codes - 1`` is clipped white),
so clipped samples never enter the response fit or the merge.  The scale of the weights does not
matter to the Debevec solve (data and smoothness rows are scaled alike) nor to the merge
(numerator and denominator are scaled alike).

References
----------
.. [1] P. E. Debevec and J. Malik, "Recovering High Dynamic Range Radiance Maps from
   Photographs", SIGGRAPH 1997, eq. (4): the hat function.
.. [2] M. Granados, B. Ajdin, M. Wand, C. Theobalt, H.-P. Seidel and H. P. A. Lensch, "Optimal
   HDR reconstruction with linear digital cameras", CVPR 2010; K. Kirk and J. F. Andersen, "Noise
   characterization of weighting schemes for combining multiple exposures", BMVC 2006: weights
   inversely proportional to the variance of each exposure's estimate.
.. [3] M. A. Robertson, S. Borman and R. L. Stevenson, "Estimation-theoretic approach to dynamic
   range enhancement using multiple exposures", J. Electronic Imaging 12(2), 2003: a Gaussian-like
   certainty function.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError

__all__ = ["hat_weights", "gaussian_weights", "uniform_weights", "noise_weights", "get_weights", "WEIGHT_NAMES"]


def hat_weights(n_codes: int = 256) -> np.ndarray:
    """Debevec & Malik's hat: ``z - z_min`` below the middle, ``z_max - z`` above, scaled to max 1.

    Parameters
    ----------
    n_codes : int
        Number of codes (256 for 8-bit input, the bin count for binned 16-bit input).

    Returns
    -------
    w : (n_codes,) float64, ``w[0] = w[-1] = 0``.

    Examples
    --------
    >>> hat_weights(5)
    array([0. , 0.5, 1. , 0.5, 0. ])
    """
    _check(n_codes)
    z = np.arange(n_codes, dtype=np.float64)
    zmax = n_codes - 1.0
    w = np.minimum(z, zmax - z)
    return w / w.max()


def gaussian_weights(n_codes: int = 256) -> np.ndarray:
    """Robertson et al.'s certainty ``exp(-4 (z - m)^2 / m^2)`` with ``m = (n-1)/2``, ends set to 0."""
    _check(n_codes)
    z = np.arange(n_codes, dtype=np.float64)
    m = (n_codes - 1.0) / 2.0
    w = np.exp(-4.0 * (z - m) ** 2 / m**2)
    w[0] = w[-1] = 0.0
    return w / w.max()


def uniform_weights(n_codes: int = 256) -> np.ndarray:
    """1 everywhere except the two clipped end codes."""
    _check(n_codes)
    w = np.ones(n_codes)
    w[0] = w[-1] = 0.0
    return w


WEIGHT_NAMES = {"hat": hat_weights, "gaussian": gaussian_weights, "uniform": uniform_weights}


def get_weights(weights, n_codes: int) -> np.ndarray:
    """Weights by name (``"hat"``, ``"gaussian"``, ``"uniform"``) or a given array, checked.

    Returns ``(n_codes,) float64``.
    """
    if isinstance(weights, str):
        try:
            return WEIGHT_NAMES[weights](n_codes)
        except KeyError:
            raise InputError(
                f"unknown weighting {weights!r}; choose one of {', '.join(sorted(WEIGHT_NAMES))}"
            ) from None
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n_codes,):
        raise InputError(f"a weight table must have {n_codes} entries, got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise InputError("weights must be finite, non-negative and not all zero")
    return w


def _check(n_codes: int) -> None:
    if int(n_codes) < 3:
        raise InputError(f"need at least 3 codes for a weighting function, got {n_codes}")


def noise_weights(
    samples: np.ndarray,
    g: np.ndarray,
    log_times: np.ndarray,
    iterations: int = 3,
    window: int = 9,
    min_count: int = 5,
) -> np.ndarray:
    """Inverse-variance weights for the log-domain merge, estimated from the stack itself.

    Each exposure's estimate ``e_ij = g(Z_ij) − ln Δt_j`` of a sampled pixel's ``ln E_i`` has an
    error whose variance ``σ²(z)`` depends on the code: quantisation (``g'(z)² / 12``), sensor
    noise, and the bias of clipping near the ends.  It is measured *leave one out*: ``e_ij`` is
    compared with the pixel's merge of its other exposures, ``x_i,−j`` (weights ``1/σ²``), whose
    own variance ``1 / Σ_k≠j σ⁻²(Z_ik)`` is subtracted from the squared difference; the result is
    averaged per code (over a ``window`` of neighbouring codes) and the weights become ``1/σ²``,
    repeated ``iterations`` times from equal variances.  (Residuals from the merge *including*
    ``e_ij`` charge a code with its partners' noise: with few, widely spaced exposures — 5 × 2 EV —
    that weighted the noisy mid codes of a film-like S-curve highest and its clean shoulder lowest,
    and the merge with the true curve was 1.3× worse than with the model's inverse variances.)
    The end codes keep weight 0.

    Parameters
    ----------
    samples : (N, P, 3) integer codes in ``[0, n)``
    g : (n, 3) log response
    log_times : (P,) ``ln Δt``
    iterations, window, min_count : estimation controls; codes whose window holds fewer than
        ``min_count`` estimates take the variance interpolated from their neighbours.

    Returns
    -------
    w : (n, 3) float64, max 1 per channel (the hat weights for a channel without enough data)
    """
    samples = np.asarray(samples)
    g = np.asarray(g, dtype=np.float64)
    n = g.shape[0]
    lt = np.asarray(log_times, dtype=np.float64).reshape(-1)
    base = hat_weights(n)
    out = np.empty((n, 3))
    for c in range(3):
        Z = samples[:, :, c].astype(np.intp)
        valid = base[Z] > 0
        keep = np.count_nonzero(valid, axis=1) >= 2  # a comparison needs another estimate
        var = _loo_variance(Z[keep], valid[keep], g[:, c], lt, base, int(iterations), int(window), min_count)
        if var is None:
            out[:, c] = base
            continue
        new = np.where(base > 0, 1.0 / var, 0.0)
        out[:, c] = new / new.max()
    return out


def _loo_variance(Z, valid, g, lt, base, iterations, window, min_count):
    """Per-code variance ``σ²(z)`` of one channel's estimates (see :func:`noise_weights`), or None.

    The invalid entries are exactly the end codes (``base`` is 0 only there), so every sum runs
    over the whole ``(N, P)`` arrays with weight 0 there, and the end bins are dropped before the
    window sums.
    """
    n = g.size
    if Z.shape[0] == 0:
        return None
    kernel = np.ones(window)
    z = np.arange(n)
    est = g[Z] - lt[None, :]
    inner = base > 0
    zf = Z.ravel()

    def window_sum(values=None):
        b = np.bincount(zf, values, minlength=n).astype(np.float64)
        b[~inner] = 0.0
        return np.convolve(b, kernel, "same")

    cnt = window_sum()
    seen = (cnt >= min_count) & inner
    if np.count_nonzero(seen) < 2:
        return None
    var = np.ones(n)
    for _ in range(iterations):
        w = np.where(inner, 1.0 / var, 0.0)[Z]
        we = w * est
        rest = w.sum(axis=1, keepdims=True) - w  # Σ_k≠j w_ik = 1 / var(x_i,−j); > 0 (≥ 2 valid per row)
        r2 = (est - (we.sum(axis=1, keepdims=True) - we) / rest) ** 2
        ssq_r = window_sum(r2.ravel())
        ssq_d = window_sum((r2 - 1.0 / rest).ravel())
        # the subtraction can leave a noisy bin at or below 0: keep at least 5 % of the raw mean
        v = np.interp(z, z[seen], np.maximum(ssq_d[seen], 0.05 * ssq_r[seen]) / cnt[seen])
        var = np.maximum(v, 1e-12)
    return var
