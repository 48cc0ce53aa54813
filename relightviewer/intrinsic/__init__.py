"""Intrinsic images: reflectance maps from photos of one view under changing light.

Front door::

    from relightviewer.intrinsic import estimate_reflectance
    result = estimate_reflectance(images, mask=None, normalize="percentile", albedo=0.8)
    result.reflectance            # (H, W, 3) float32, R
    result.illumination(t)        # (H, W, 3) float32, L_t = I_t / R, computed on request

Modules: :mod:`~relightviewer.intrinsic.weiss2001` (the estimator), :mod:`.poisson` (DCT
least-squares integration), :mod:`.rectify` (four-point homography to a wall texture),
:mod:`.lmse` (Grosse et al. 2009 error), :mod:`.synthetic` (a wall through a day, with ground
truth), :mod:`.baselines` (per-pixel median / max), :mod:`.linearize` (LDR code linearisation),
:mod:`.sequence` (files → linear images + validity mask, as the CLI and the viewer load them).

From files (what ``relightviewer reflectance`` does)::

    from relightviewer.intrinsic import load_sequence, estimate_reflectance, rectify
    seq = load_sequence(paths, linearize="srgb", mask="mask.png")
    result = estimate_reflectance(seq.images, seq.mask, saturation=seq.saturation, progress=cb)
    texture = rectify(result.reflectance, corners, (1024, 768))
"""

from __future__ import annotations

from relightviewer.errors import InputError
from relightviewer.intrinsic.baselines import BASELINES, baseline_reflectance
from relightviewer.intrinsic.lmse import lmse
from relightviewer.intrinsic.rectify import CORNER_ORDER, homography, rectify
from relightviewer.intrinsic.sequence import ImageSequence, load_sequence
from relightviewer.intrinsic.synthetic import WallSequence, synthetic_wall
from relightviewer.intrinsic.weiss2001 import NORMALIZATIONS, ReflectanceResult, weiss_reflectance
from relightviewer.progress import ProgressFn

__all__ = [
    "METHODS",
    "NORMALIZATIONS",
    "CORNER_ORDER",
    "ReflectanceResult",
    "WallSequence",
    "ImageSequence",
    "load_sequence",
    "estimate_reflectance",
    "weiss_reflectance",
    "baseline_reflectance",
    "rectify",
    "homography",
    "lmse",
    "synthetic_wall",
]

#: Estimators selectable by name: Weiss (2001) and the two naive baselines.
METHODS = ("weiss2001", *BASELINES)


def estimate_reflectance(
    images,
    mask=None,
    *,
    method: str = "weiss2001",
    normalize: str = "percentile",
    albedo: float = 0.8,
    percentile: float = 99.0,
    dark: float = 0.0,
    saturation: float | None = None,
    keep_images: bool = True,
    workers: int | None = None,
    progress: ProgressFn | None = None,
) -> ReflectanceResult:
    """Reflectance of a fixed view from ``N >= 2`` images under changing light.

    Parameters
    ----------
    images : (N, H, W, C) array or sequence of (H, W, C) / (H, W) arrays
        Linear intensities (HDR radiance maps, or LDR codes — linearise them with
        :mod:`relightviewer.intrinsic.linearize` for a linear texture).
    mask : (H, W), (N, H, W) or (N, H, W, C) bool, optional
        True where pixels (samples) may be used.
    method : {"weiss2001", "median", "max"}
    normalize : {"percentile", "white", "input", "none"}
        See :data:`relightviewer.intrinsic.weiss2001.NORMALIZATIONS`; default: the inputs'
        colour, the 99th luminance percentile at ``albedo``.
    albedo, percentile : float
    dark, saturation : float
        Samples ``<= dark`` or ``>= saturation`` are excluded (zeros; clipped LDR highlights).
    keep_images : bool
        Keep references to ``images`` for :meth:`ReflectanceResult.illumination`.
    workers : int, optional
        Threads (Weiss only).
    progress : callable, optional
        ``progress(fraction, message)``; may raise ``CancelledError`` to stop the job.

    Returns
    -------
    ReflectanceResult
    """
    common = dict(
        normalize=normalize,
        albedo=albedo,
        percentile=percentile,
        dark=dark,
        saturation=saturation,
        keep_images=keep_images,
        progress=progress,
    )
    if method == "weiss2001":
        return weiss_reflectance(images, mask, workers=workers, **common)
    if method in BASELINES:
        return baseline_reflectance(images, mask, method=method, **common)
    raise InputError(f"unknown reflectance method {method!r}; choose one of {', '.join(METHODS)}")
