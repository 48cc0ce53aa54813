"""Automatic exposure from an HDR frame: Reinhard's key-value rule.

Reinhard et al. scale a scene so that its *log-average* (geometric-mean) luminance maps to a
"key" — 0.18, a mid-grey card, for a normal-key scene:

.. math::  \\bar L = \\exp\\Big(\\frac1N \\sum_{x,y} \\log L(x, y)\\Big), \\qquad
           \\text{exposure} = \\log_2 \\frac{a}{\\bar L}, \\quad a = 0.18

so ``H · 2^exposure`` has a geometric mean of ``a`` before the tone mapper.  The viewer uses it
once, on the first complete frame, when the user gave no ``--exposure`` (the default scene's
probes are in units where 1.0 = 10^4 cd/m², so exposure 0 is far off), and again whenever the
panel's *auto* button is pressed.

Two choices differ from the paper's global operator, both so that a few pixels cannot decide
the exposure of the whole picture:

* the brightest ``ignore_brightest`` fraction of the pixels (1 % by default) is left out, so the
  sun disc or a specular glint does not drag the exposure down;
* pixels of zero (or negative, or non-finite) luminance are left out instead of Reinhard's
  ``log(δ + L)``: a black background colour is not part of the scene to expose.

The frame is sampled on a regular grid of at most ``max_samples`` pixels (a strided view, no
copy), which for a 1080p frame costs a few milliseconds.

References
----------
E. Reinhard, M. Stark, P. Shirley, J. Ferwerda, "Photographic tone reproduction for digital
images", ACM Transactions on Graphics 21(3) (SIGGRAPH 2002), 267–276 — eq. 1 (log-average
luminance) and eq. 2 (the key value ``a``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from relightviewer.errors import InputError

__all__ = ["KEY_VALUE", "IGNORE_BRIGHTEST", "REC709_LUMINANCE", "KeyValueExposure", "key_value_exposure",
           "meter_exposure", "MODEL_METER_MIN",
           "log_average_luminance"]  # fmt: skip

#: Reinhard's key for a normal-key scene (a mid-grey card).
KEY_VALUE = 0.18
#: Fraction of the brightest pixels left out of the log-average (a sun, glints).
IGNORE_BRIGHTEST = 0.01
#: Luminance weights of linear Rec. 709 / sRGB primaries.
REC709_LUMINANCE = (0.2126, 0.7152, 0.0722)


@dataclass(frozen=True)
class KeyValueExposure:
    """The result of :func:`key_value_exposure`.

    Attributes
    ----------
    exposure : float
        Stops to apply (``H · 2^exposure``).
    log_average : float
        Geometric-mean luminance of the pixels used (the frame's units).
    pixels : int
        How many sampled pixels entered the mean.
    """

    exposure: float
    log_average: float
    pixels: int


def _luminance_samples(hdr: np.ndarray, max_samples: int, mask: np.ndarray | None) -> np.ndarray:
    hdr = np.asarray(hdr)
    if hdr.ndim == 3 and hdr.shape[2] in (3, 4):
        rgb = True
    elif hdr.ndim == 2:
        rgb = False
    else:
        raise InputError(f"auto exposure needs an (H, W, 3) or (H, W) HDR frame, got shape {hdr.shape}")
    h, w = hdr.shape[:2]
    if h == 0 or w == 0:
        raise InputError("auto exposure needs a non-empty HDR frame")
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (h, w):
            raise InputError(f"auto exposure: the mask is {mask.shape}, the frame {(h, w)}")
    step = max(1, math.ceil(math.sqrt(h * w / max(int(max_samples), 1))))
    view = hdr[::step, ::step]
    if rgb:
        lum = view[..., :3].astype(np.float64) @ np.asarray(REC709_LUMINANCE, np.float64)
    else:
        lum = view.astype(np.float64)
    if mask is not None:
        lum = lum[mask[::step, ::step]]
    lum = lum.ravel()
    return lum[np.isfinite(lum) & (lum > 0)]


def log_average_luminance(hdr: np.ndarray, ignore_brightest: float = IGNORE_BRIGHTEST, max_samples: int = 1 << 18,
                          mask: np.ndarray | None = None) -> tuple[float, int] | None:  # fmt: skip
    """Geometric-mean luminance of a linear HDR frame (Reinhard et al. 2002, eq. 1).

    Parameters
    ----------
    hdr : (H, W, 3) or (H, W) array
        Linear RGB (Rec. 709 primaries) or luminance, any units.
    ignore_brightest : float
        Fraction in [0, 1) of the brightest sampled pixels left out.
    max_samples : int
        At most about this many pixels are read (a regular grid).
    mask : (H, W) bool array, optional
        Only these pixels (e.g. the model's).

    Returns
    -------
    (float, int) or None
        The log-average and the number of pixels it used; ``None`` when no pixel has a
        positive, finite luminance (a black frame has no exposure to find).
    """
    f = float(ignore_brightest)
    if not 0.0 <= f < 1.0:
        raise InputError(f"ignore_brightest must be a fraction in [0, 1), got {ignore_brightest!r}")
    lum = _luminance_samples(hdr, max_samples, mask)
    if lum.size == 0:
        return None
    keep = max(1, math.ceil(lum.size * (1.0 - f)))
    if keep < lum.size:
        lum = np.partition(lum, keep - 1)[:keep]  # the `keep` darkest
    return float(np.exp(np.mean(np.log(lum)))), int(lum.size)


def key_value_exposure(hdr: np.ndarray, key: float = KEY_VALUE, ignore_brightest: float = IGNORE_BRIGHTEST,
                       max_samples: int = 1 << 18,
                       mask: np.ndarray | None = None) -> KeyValueExposure | None:  # fmt: skip
    """The exposure that maps the frame's log-average luminance to ``key``.

    ``exposure = log2(key / L̄)`` with ``L̄`` from :func:`log_average_luminance` (the brightest
    ``ignore_brightest`` fraction and black pixels left out).  Returns ``None`` for a frame
    with no positive luminance.

    Examples
    --------
    >>> import numpy as np
    >>> frame = np.full((4, 4, 3), 0.72, np.float32)    # a uniform frame of luminance 0.72
    >>> round(key_value_exposure(frame).exposure, 6)     # log2(0.18 / 0.72) = -2 stops
    -2.0
    """
    key = float(key)
    if not (math.isfinite(key) and key > 0):
        raise InputError(f"the key value must be > 0, got {key!r}")
    found = log_average_luminance(hdr, ignore_brightest, max_samples, mask)
    if found is None:
        return None
    mean, n = found
    return KeyValueExposure(math.log2(key / mean), mean, n)


#: The least fraction of the view a model must cover for :func:`meter_exposure` to meter on it.
MODEL_METER_MIN = 0.01


def meter_exposure(hdr: np.ndarray, mask: np.ndarray | None = None,
                   min_cover: float = MODEL_METER_MIN) -> tuple[KeyValueExposure | None, str]:  # fmt: skip
    """:func:`key_value_exposure` metered on the model's pixels when ``mask`` ``(H, W)`` bool
    covers at least ``min_cover`` of the view (a dark studio background must not burn out the
    building), else on the whole frame (also when the model is black).  Returns the exposure
    (``None``: a black frame) and where it metered, for the panel (``"model (43 % of view)"``,
    ``"whole frame (no model)"`` ...)."""
    from relightviewer.errors import InputError

    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != np.shape(hdr)[:2]:
            raise InputError(f"auto exposure: the model mask is {mask.shape}, the frame {np.shape(hdr)[:2]}")
        cover = float(mask.mean())
        if cover >= min_cover:
            where = f"model ({100 * cover:.0f} % of view)"
        else:
            where, mask = "whole frame (model < 1 %)", None
    else:
        where = "whole frame (no model)"
    found = key_value_exposure(hdr, KEY_VALUE, IGNORE_BRIGHTEST, mask=mask)
    if found is None and mask is not None:  # a black model (no light on it): meter on the frame
        found, where = key_value_exposure(hdr, KEY_VALUE, IGNORE_BRIGHTEST), "whole frame (model black)"
    return found, where
