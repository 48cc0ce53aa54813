"""The local mean squared error of Grosse et al. (2009), scale-invariant per window.

``LMSE(true, est) = Σ_w min_α ‖true_w − α est_w‖² / Σ_w ‖true_w‖²`` over square windows ``w``
of ``window`` pixels placed every ``step`` pixels (the MIT intrinsic-images benchmark uses 20
and 10).  Each window gets its own best scale ``α`` (so the error ignores the one free
constant of an intrinsic decomposition and slow drifts), and the sum is normalised by the
error of the all-zero estimate, so 0 is perfect and 1 is as bad as predicting nothing.

References
----------
.. [1] R. Grosse, M. K. Johnson, E. H. Adelson, W. T. Freeman, "Ground truth dataset and
   baseline evaluations for intrinsic image algorithms", ICCV 2009 (``local_error`` in the
   released ``intrinsic.py``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["lmse", "window_sums"]


def window_sums(a: np.ndarray, window: int, step: int) -> np.ndarray:
    """Sums of ``a`` over ``window × window`` windows every ``step`` pixels, via integral images.

    Parameters
    ----------
    a : (H, W) array
    window, step : int
        A window larger than the image along an axis is clipped to the image (one window).

    Returns
    -------
    (nH, nW) float64
    """
    h, w = a.shape
    wh, ww = min(window, h), min(window, w)
    s = np.zeros((h + 1, w + 1), np.float64)
    np.cumsum(np.cumsum(a, axis=0, dtype=np.float64), axis=1, out=s[1:, 1:])
    r = np.arange(0, h - wh + 1, step)
    c = np.arange(0, w - ww + 1, step)
    r0, c0 = r[:, None], c[None, :]
    return s[r0 + wh, c0 + ww] - s[r0, c0 + ww] - s[r0 + wh, c0] + s[r0, c0]


def lmse(true, estimate, mask=None, *, window: int = 20, step: int = 10) -> float:
    """Grosse et al. (2009) local, scale-invariant mean squared error.

    Parameters
    ----------
    true, estimate : (H, W) or (H, W, C) arrays
        Ground truth and estimate (e.g. reflectance).  With channels, each channel gets its own
        scale in every window and the sums run over all channels.
    mask : (H, W) bool, optional
        Pixels to score (True); default all.
    window, step : int
        Window size and spacing in pixels (20 and 10 in the MIT benchmark).

    Returns
    -------
    float
        ``Σ_w min_α ‖m·(true − α est)‖² / Σ_w ‖m·true‖²`` (0 = perfect, 1 = as bad as zero).
        As in the reference code, ``α = 0`` in a window where the estimate is (nearly) zero.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.random.default_rng(0).random((40, 40))
    >>> round(lmse(t, 3.0 * t), 12)
    0.0
    """
    t = np.asarray(true, np.float64)
    e = np.asarray(estimate, np.float64)
    if t.shape != e.shape:
        raise ValueError(f"true {t.shape} and estimate {e.shape} must have one shape")
    if t.ndim == 2:
        t, e = t[..., None], e[..., None]
    if t.ndim != 3:
        raise ValueError(f"expected (H, W) or (H, W, C) arrays, got {t.shape}")
    m = np.ones(t.shape[:2], np.float64) if mask is None else np.asarray(mask, bool).astype(np.float64)
    if m.shape != t.shape[:2]:
        raise ValueError(f"mask {m.shape} must be {t.shape[:2]}")
    if window < 1 or step < 1:
        raise ValueError("window and step must be positive")
    ssq = total = 0.0
    for ch in range(t.shape[2]):
        tc, ec = t[..., ch], e[..., ch]
        stt = window_sums(m * tc * tc, window, step)
        ste = window_sums(m * tc * ec, window, step)
        see = window_sums(m * ec * ec, window, step)
        alpha = np.where(see > 1e-5, ste / np.where(see > 1e-5, see, 1.0), 0.0)
        # ‖t − α e‖² = Σtt − 2α Σte + α² Σee, clipped at 0 against rounding.
        ssq += float(np.sum(np.maximum(stt - 2.0 * alpha * ste + alpha * alpha * see, 0.0)))
        total += float(np.sum(stt))
    if total <= 0.0:
        raise ValueError("the ground truth is zero everywhere in the scored windows: LMSE is undefined")
    return ssq / total
