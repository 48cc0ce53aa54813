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
.. [2] M. A. Robertson, S. Borman and R. L. Stevenson, "Estimation-theoretic approach to dynamic
   range enhancement using multiple exposures", J. Electronic Imaging 12(2), 2003: a Gaussian-like
   certainty function.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError

__all__ = ["hat_weights", "gaussian_weights", "uniform_weights", "get_weights", "WEIGHT_NAMES"]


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
