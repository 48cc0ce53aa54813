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

__all__ = ["hat_weights", "gaussian_weights", "uniform_weights", "noise_weights", "camera_model_variance",
           "get_weights", "WEIGHT_NAMES", "CAMERA_MODEL_MAX_CODES", "CAMERA_MODEL_MARGIN"]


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
    camera_model: bool = True,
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

    With ``camera_model`` (fits of up to :data:`CAMERA_MODEL_MAX_CODES` codes) that per-code
    estimate is bounded from below: the variance is ``max(σ²_loo(z), σ²_cam(z))``, where ``σ²_cam``
    is a camera noise model fitted to the same samples (:func:`camera_model_variance`: shot noise,
    read noise, and quantisation ``g'(z)²/12``; Granados et al. 2010, Hasinoff et al. 2010).  The
    model has two free numbers per channel instead of one per code, so it is not carried away by
    the sampling noise of each code's few residuals (with 3–5 exposures the leave-one-out
    estimate is badly conditioned: each pixel's residuals mix two or three codes' variances); the
    maximum keeps the data's word where they show more error than the model allows (a recovered
    curve that is wrong near an end, the bias of codes next to the clip).

    Parameters
    ----------
    samples : (N, P, 3) integer codes in ``[0, n)``
    g : (n, 3) log response
    log_times : (P,) ``ln Δt``
    iterations, window, min_count : estimation controls; codes whose window holds fewer than
        ``min_count`` estimates take the variance interpolated from their neighbours.
    camera_model : bool
        Bound the estimated variance from below by the fitted camera noise model (see above).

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
        if camera_model and n <= CAMERA_MODEL_MAX_CODES:
            Zk = Z[keep]
            cam = camera_model_variance(Zk[:: max(1, Zk.shape[0] // CAMERA_MODEL_SAMPLES)], g[:, c], lt)
            if cam is not None:
                var = np.maximum(var, cam)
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


#: :func:`noise_weights` bounds its estimate by the camera model for fits of up to this many codes
#: (8-bit input: the quantisation term ``g'²/12`` is that of one code per bin; binned 16-bit data
#: would need the bin's own code spread).
CAMERA_MODEL_MAX_CODES = 256
#: Share of the code range at either end whose residuals the camera-model fit leaves out (codes
#: 0–12 and 243–255 of 8 bits): next to the clip the noise is cut off and a recovered curve is least
#: certain (at 10 × 1 EV on a long-shoulder S-curve ``g`` was 0.35 off at code 254), and those
#: errors, larger than any noise, would be read as shot or read noise.
CAMERA_MODEL_MARGIN = 0.05
#: The camera-model fit of :func:`noise_weights` uses every k-th sample, k the largest that leaves at
#: least this many (two numbers to fit; all 4096 gave the same merge errors on the long-shoulder stacks).
CAMERA_MODEL_SAMPLES = 2048
#: Reweighted least-squares passes of the camera-model fit.
CAMERA_MODEL_PASSES = 3


def camera_model_variance(Z: np.ndarray, g: np.ndarray, log_times: np.ndarray,
                          margin: float = CAMERA_MODEL_MARGIN, passes: int = CAMERA_MODEL_PASSES) -> np.ndarray | None:
    """One channel's per-code variance of ``g(z) − ln Δt`` from a camera noise model fitted to the
    samples: ``σ²(z) = a·e^(−g̃(z)) + b·e^(−2 g̃(z)) + g'(z)²/12`` (``g̃ = g − g(mid)``).

    A code ``z`` stands for the exposure ``X = e^g(z)``; sensor noise of variance ``s² X + r²``
    (shot and read) gives ``ln X`` the variance ``s²/X + r²/X²`` to first order, and rounding to a
    code adds ``g'²/12`` (known from the curve: no free parameter).  ``a, b ≥ 0`` are fitted to the
    squared differences of each sample's estimates in two exposures, whose
    expectation is ``σ²(z_j) + σ²(z_k)`` (independent noise; no merge, so no weights enter the
    fit), by least squares reweighted by the model's ``1/(σ²_j + σ²_k)`` (the variance of a squared
    Gaussian difference is proportional to its mean squared), over the pairs of exposures next to
    each other in time and the codes inside ``margin`` of the range from either end.

    Parameters
    ----------
    Z : (N, P) integer codes of one channel
    g : (n,) log response
    log_times : (P,) ``ln Δt``

    Returns
    -------
    (n,) float64 variances (> 0), or None with fewer than 16 pairs inside the margin.
    """
    g = np.asarray(g, dtype=np.float64)
    n = g.size
    lo = int(round(margin * (n - 1)))
    lt = np.asarray(log_times, dtype=np.float64).reshape(-1)
    Z = np.asarray(Z, dtype=np.intp)
    inside = np.zeros(n, dtype=bool)
    inside[max(lo, 1) : n - max(lo, 1)] = True
    order = np.argsort(lt, kind="stable")
    j, k = order[:-1], order[1:]  # exposures next to each other in time see most pixels together
    ZT = np.ascontiguousarray(Z.T)
    est = g[ZT] - lt[:, None]
    both = inside[ZT[j]] & inside[ZT[k]]
    if np.count_nonzero(both) < 16:
        return None
    # the model depends on the pair of codes only: sum the squared differences per code pair
    # (pairs with a code outside the margin go to one extra bin, dropped)
    pair = np.where(both, ZT[j] * n + ZT[k], n * n).ravel()
    count = np.bincount(pair, minlength=n * n + 1)[: n * n]
    used = np.flatnonzero(count)
    count = count[used].astype(np.float64)
    d2_sum = np.bincount(pair, np.square(est[j] - est[k]).ravel(), minlength=n * n + 1)[used]
    zj, zk = used // n, used % n
    gt = np.clip(g - g[n // 2], -100.0, 100.0)  # a hand-made curve's extremes must not overflow
    shot, read = np.exp(-gt), np.exp(-2.0 * gt)
    quant = np.gradient(g) ** 2 / 12.0
    a0, a1 = shot[zj] + shot[zk], read[zj] + read[zk]
    q = quant[zj] + quant[zk]
    y_sum = d2_sum - count * q  # Σ over the pair's samples of (d² − the rounding part)
    s2 = np.ones(used.size)  # the squared reweighting of each code pair's rows
    theta = np.zeros(2)
    # 2 × 2 normal equations by plain sums: no BLAS call (a thread pool on a busy machine costs ms)
    for _ in range(int(passes)):
        cw, yw = count * s2, s2 * y_sum
        G = np.array([[np.sum(cw * a0 * a0), np.sum(cw * a0 * a1)], [0.0, np.sum(cw * a1 * a1)]])
        G[1, 0] = G[0, 1]
        theta = _nonnegative_lstsq(G, np.array([np.sum(yw * a0), np.sum(yw * a1)]))
        s2 = 1.0 / np.maximum(theta[0] * a0 + theta[1] * a1 + q, 1e-12) ** 2
    return np.maximum(theta[0] * shot + theta[1] * read + quant, 1e-12)


def _nonnegative_lstsq(G: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``argmin θᵀGθ − 2 rᵀθ`` over ``θ ≥ 0`` for two unknowns (least squares from its normal
    equations ``G = AᵀA``, ``r = Aᵀy``): the unconstrained solution if it is non-negative, else the
    better of the two one-column fits (clipped at 0)."""
    det = G[0, 0] * G[1, 1] - G[0, 1] ** 2
    if det > 1e-12 * G[0, 0] * G[1, 1]:
        theta = np.array([G[1, 1] * r[0] - G[0, 1] * r[1], G[0, 0] * r[1] - G[0, 1] * r[0]]) / det
        if np.all(theta >= 0):
            return theta
    best, out = np.inf, np.zeros(2)
    for i in range(2):
        cand = np.zeros(2)
        cand[i] = max(r[i] / G[i, i], 0.0) if G[i, i] > 0 else 0.0
        res = G[i, i] * cand[i] ** 2 - 2.0 * r[i] * cand[i]
        if res < best:
            best, out = res, cand
    return out
