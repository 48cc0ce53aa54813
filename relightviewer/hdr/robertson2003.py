"""Robertson, Borman & Stevenson 2003: response recovery by alternating maximum likelihood.

With the linear inverse response ``I(z)`` (exposure per code) and irradiances ``E_i``, the method
alternates

    E_i = Σ_j w(Z_ij) Δt_j I(Z_ij) / Σ_j w(Z_ij) Δt_j²          (irradiance given the curve)
    I(m) = mean{ E_i Δt_j : Z_ij = m }                          (curve given the irradiances)

normalising ``I(z_mid) = 1`` after each step, until the curve stops changing.  The merge uses the
first equation over the whole image.  Codes that no sample shows are interpolated in ``ln I``.

References
----------
.. [1] M. A. Robertson, S. Borman and R. L. Stevenson, "Estimation-theoretic approach to dynamic
   range enhancement using multiple exposures", J. Electronic Imaging 12(2):219–228, 2003.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError
from relightviewer.hdr.weights import get_weights

__all__ = ["solve_response_robertson", "robertson_merge_luts"]


def solve_response_robertson(
    samples: np.ndarray,
    times: np.ndarray,
    n_codes: int = 256,
    weights="gaussian",
    max_iterations: int = 400,
    tolerance: float = 1e-5,
    anchor: int | None = None,
) -> tuple[np.ndarray, dict]:
    """Estimate the log response ``g = ln I`` of each channel.

    Parameters
    ----------
    samples : (N, P, 3) integer codes in ``[0, n_codes)``
    times : (P,) seconds
    weights : str or (n_codes,) array (Gaussian-like certainty by default)
    max_iterations, tolerance : stop when ``max |Δ ln I| < tolerance`` over observed codes

    Returns
    -------
    g : (n_codes, 3) float64 with ``g[anchor] = 0``
    info : dict with ``iterations`` (3,), ``converged`` (3,)
    """
    samples = np.asarray(samples)
    if samples.ndim != 3 or samples.shape[2] != 3:
        raise InputError(f"samples must be (N, P, 3), got {samples.shape}")
    n = int(n_codes)
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    w = get_weights(weights, n)
    anchor = n // 2 if anchor is None else int(anchor)
    z_all = np.arange(n, dtype=np.float64)
    g = np.empty((n, 3))
    iters, conv = [], []
    for c in range(3):
        Z = samples[:, :, c].astype(np.intp)
        Wz = w[Z]
        keep = Wz.sum(axis=1) > 0
        Z, Wz = Z[keep], Wz[keep]
        if Z.shape[0] == 0:
            raise InputError(f"no sample is unclipped in any exposure in channel {'RGB'[c]}")
        zf = Z.ravel()
        count = np.bincount(zf, minlength=n).astype(np.float64)
        seen = count > 0
        tw = Wz * t[None, :]
        den = (tw * t[None, :]).sum(axis=1)
        I = np.maximum(z_all, 0.5) / anchor  # linear start
        done = False
        k = 0
        while k < max_iterations:
            k += 1
            E = (tw * I[Z]).sum(axis=1) / den
            s = np.bincount(zf, (E[:, None] * t[None, :]).ravel(), minlength=n)
            new = np.empty(n)
            new[seen] = s[seen] / count[seen]
            lg = np.log(np.maximum(new[seen], 1e-300))
            new = np.exp(np.interp(z_all, z_all[seen], lg))
            new /= np.interp(anchor, z_all, new)
            change = np.max(np.abs(np.log(new[seen]) - np.log(I[seen])))
            I = new
            if change < tolerance:
                done = True
                break
        g[:, c] = np.log(I)
        iters.append(k)
        conv.append(done)
    return g, {"iterations": iters, "converged": conv}


def robertson_merge_luts(g_lut: np.ndarray, times: np.ndarray, weights: np.ndarray):
    """Tables of ``E = Σ w Δt I / Σ w Δt²``: ``num (P, N, 3)``, ``den (P, N, 3)`` (float64)."""
    t = np.asarray(times, dtype=np.float64)
    I = np.exp(g_lut)
    w = (weights.reshape(weights.shape[0], -1) * np.ones((1, 3)))[None]
    num = w * t[:, None, None] * I[None]
    den = w * (t * t)[:, None, None]
    return num, den
