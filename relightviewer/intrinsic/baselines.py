"""Naive reflectance baselines: the per-pixel median and the per-pixel maximum over time.

Both ignore the structure of the problem: the median image keeps every shadow that covers a
pixel in more than half of the frames, the maximum keeps the brightest moment of each pixel
(and its noise, highlights and passers-by).  They are what Weiss (2001) is measured against in
the tests and the benchmark.  Invalid samples (zero, saturated, masked) are excluded like in
:func:`relightviewer.intrinsic.weiss2001.weiss_reflectance`.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError
from relightviewer.intrinsic.weiss2001 import (
    LUMINANCE_WEIGHTS,
    NORMALIZATIONS,
    ReflectanceResult,
    as_image_list,
    as_mask,
    masked_median,
)
from relightviewer.progress import ProgressFn, report

__all__ = ["BASELINES", "baseline_reflectance"]

BASELINES = ("median", "max")


def baseline_reflectance(
    images,
    mask=None,
    *,
    method: str = "median",
    normalize: str = "percentile",
    albedo: float = 0.8,
    percentile: float = 99.0,
    dark: float = 0.0,
    saturation: float | None = None,
    keep_images: bool = True,
    progress: ProgressFn | None = None,
) -> ReflectanceResult:
    """Per-pixel median or maximum over the valid samples of each pixel.

    Parameters are those of :func:`~relightviewer.intrinsic.weiss2001.weiss_reflectance`;
    ``method`` is ``"median"`` or ``"max"``.  Pixels with no valid sample take the plain
    median/maximum of all samples.  ``normalize``: ``"input"`` and ``"none"`` keep the input
    units, ``"percentile"`` and ``"white"`` scale as in Weiss.

    Returns
    -------
    ReflectanceResult
        ``reflectance`` may contain zeros (a pixel black in every image).
    """
    if method not in BASELINES:
        raise InputError(f"unknown baseline {method!r}; choose one of {', '.join(BASELINES)}")
    if normalize not in NORMALIZATIONS:
        raise InputError(f"unknown normalisation {normalize!r}; choose one of {', '.join(NORMALIZATIONS)}")
    ims = as_image_list(images)
    n = len(ims)
    h, w, c = ims[0].shape
    m = as_mask(mask, n, h, w, c)
    out = np.empty((h, w, c), np.float32)
    coverage = np.empty((h, w, c), np.uint16)
    rows = max(1, (8 << 20) // max(1, 4 * n * w))
    for r0 in range(0, h, rows):
        r1 = min(h, r0 + rows)
        for ch in range(c):
            stack = np.stack([np.asarray(im[r0:r1, :, ch], np.float32) for im in ims])
            valid = np.isfinite(stack) & (stack > dark)
            if saturation is not None:
                valid &= stack < saturation
            if m is not None:
                valid &= m[r0:r1] if m.ndim == 2 else (m[:, r0:r1] if m.ndim == 3 else m[:, r0:r1, :, ch])
            plain = np.median(stack, axis=0) if method == "median" else stack.max(axis=0)
            vals = np.where(valid, stack, np.nan)
            if method == "median":
                est, cnt = masked_median(vals)
            else:
                cnt = valid.sum(axis=0)
                est = np.max(np.where(valid, stack, -np.inf), axis=0)
            out[r0:r1, :, ch] = np.where(cnt > 0, est, plain)
            coverage[r0:r1, :, ch] = cnt
        report(progress, r1 / h, f"{method} baseline")
    scale = np.ones((c,), np.float64)
    covered = coverage.min(axis=2) > 0
    if normalize == "percentile":
        wts = np.asarray(LUMINANCE_WEIGHTS if c == 3 else [1.0 / c] * c)
        ref = np.percentile(out[covered] @ wts, percentile) if covered.any() else 0.0
        scale[:] = albedo / ref if ref > 0 else 1.0
    elif normalize == "white":
        for ch in range(c):
            ref = np.percentile(out[covered, ch], percentile) if covered.any() else 0.0
            scale[ch] = albedo / ref if ref > 0 else 1.0
    out *= scale.astype(np.float32)
    return ReflectanceResult(
        reflectance=out,
        coverage=coverage.min(axis=2),
        offsets=np.log(scale),
        normalize=normalize,
        albedo=float(albedo),
        percentile=float(percentile),
        method=method,
        images=ims if keep_images else None,
    )
