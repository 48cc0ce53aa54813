"""Reflectance from a sequence of photos under changing light (Weiss 2001).

Model: each image is ``I_t(p) = R(p) · L_t(p)`` with a fixed reflectance ``R`` and a changing
illumination ``L_t``.  In the log domain the product becomes a sum; illumination images of
outdoor scenes are *sparse* under derivative filters (shadow edges are thin and move), so the
maximum-likelihood estimate of each derivative of ``log R`` under a Laplacian prior is the
per-pixel **median over t** of that derivative of ``log I_t``.  ``log R`` is then recovered from
the two median derivative images by the pseudo-inverse of the derivative filters, a Poisson
problem solved with a DCT (:mod:`relightviewer.intrinsic.poisson`).

Steps, per colour channel:

1. ``log I_t`` with every sample that is zero / below ``dark``, at or above ``saturation``, non
   finite, or outside the user mask marked invalid (NaN), never fed to the logarithm;
2. horizontal and vertical forward differences ``[-1, 1]`` (a difference is invalid if either
   of its pixels is);
3. the median over t of the *valid* differences only (sorted with the NaNs last, the middle of
   the valid entries taken per pixel; edges with no valid sample at all are marked unknown);
4. least-squares integration; unknown edges get a small weight and a zero target (a smooth fill
   that cannot disturb the known part), solved by DCT-preconditioned conjugate gradients;
5. one multiplicative constant per channel fixed by the normalisation rule (see
   :data:`NORMALIZATIONS`).

The work runs over blocks of rows in a thread pool (numpy releases the GIL in ``sort``), on
float32 blocks of ``N × rows × W`` samples, so the memory beyond the inputs is a few tens of MB
plus the ``(H, W)`` results.

References
----------
.. [1] Y. Weiss, "Deriving intrinsic images from image sequences", Proc. ICCV 2001, vol. 2,
   pp. 68–75.
.. [2] Y. Matsushita, S. Lin, S. B. Kang, H.-Y. Shum, "Estimating intrinsic images from image
   sequences with biased illumination", ECCV 2004 (the same median-of-derivatives estimator).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field

import numpy as np

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.intrinsic.poisson import integrate_gradients
from relightviewer.progress import ProgressFn, report, sub_range
from relightviewer.validate import real_array

__all__ = [
    "NORMALIZATIONS",
    "LUMINANCE_WEIGHTS",
    "ReflectanceResult",
    "LogGradientMedians",
    "as_image_list",
    "as_mask",
    "masked_median",
    "median_log_gradients",
    "normalize_log_reflectance",
    "weiss_reflectance",
]

#: Normalisation rules for the one free constant per channel (``log R`` is known only up to an
#: additive constant per channel):
#:
#: ``"percentile"`` (default)
#:     per-channel constants such that the illumination images have a geometric mean of 1 in
#:     every channel over the valid samples (so ``R`` keeps the colour of the inputs), then one
#:     common scale such that the ``percentile``-th percentile of the luminance of ``R`` (Rec. 709
#:     weights) equals ``albedo``;
#: ``"white"``
#:     each channel's ``percentile``-th percentile equals ``albedo`` (the brightest surfaces come
#:     out neutral: a white balance on the reflectance);
#: ``"input"``
#:     only the per-channel constants of ``"percentile"``: ``R`` in the units of the inputs, the
#:     illumination images have geometric mean 1 (for HDR inputs: an HDR "median image");
#: ``"none"``
#:     the raw solution: ``log R`` has zero mean over the image in every channel.
NORMALIZATIONS = ("percentile", "white", "input", "none")

#: Rec. 709 / sRGB luminance weights used by the ``"percentile"`` rule.
LUMINANCE_WEIGHTS = (0.2126, 0.7152, 0.0722)

#: Weight of a difference equation that no image constrains (target 0: a smooth fill).
FILL_WEIGHT = 1e-4


def as_image_list(images) -> list[np.ndarray]:
    """Validate an image sequence; returns a list of ``(H, W, C)`` views (no copies).

    Parameters
    ----------
    images : (N, H, W, C) or (N, H, W) array, or a sequence of (H, W, C) / (H, W) arrays
        Real-valued, all of one shape; ``C`` is 1 or 3 (any count works).

    Raises
    ------
    InputError
        Fewer than two images, or not image-shaped.
    ShapeMismatchError
        Images of different sizes or channel counts.
    """
    if isinstance(images, np.ndarray):
        if images.ndim == 3 and images.shape[-1] in (3, 4):
            raise InputError(
                f"an array of shape {images.shape} is ambiguous (one RGB image, or {images.shape[0]} grey images "
                f"{images.shape[2]} pixels wide?); pass a list of images or an (N, H, W, C) array"
            )
        if images.ndim == 3:
            images = images[..., None]
        if images.ndim != 4:
            raise InputError(f"an image stack must be (N, H, W) or (N, H, W, C), got shape {images.shape}")
        out = list(images)
    else:
        out = []
        for i, im in enumerate(images):
            a = np.asarray(im)
            if a.ndim == 2:
                a = a[..., None]
            if a.ndim != 3:
                raise InputError(f"image {i}: must be (H, W) or (H, W, C), got shape {a.shape}")
            out.append(a)
    if len(out) < 2:
        raise InputError(
            f"Weiss reflectance needs at least 2 images of the same view under different light, got {len(out)}"
        )
    shape = out[0].shape
    for i, a in enumerate(out):
        if a.shape != shape:
            raise ShapeMismatchError(f"image {i} has shape {a.shape}, image 0 has {shape}: all must match")
        real_array(a, f"image {i}")  # the dtype policy of relightviewer.validate (no copy)
    if shape[0] < 1 or shape[1] < 1 or shape[2] < 1:
        raise InputError(f"images are empty (shape {shape})")
    return out


def as_mask(mask, n: int, h: int, w: int, c: int | None = None) -> np.ndarray | None:
    """Validate a user mask; True where a sample may be used.

    Accepted shapes: ``(H, W)`` (all images), ``(N, H, W)`` (per image), ``(N, H, W, C)`` (per
    sample, e.g. clipped channels), or ``(H, W, K)`` (a mask *image*: its first channel).
    """
    if mask is None:
        return None
    m = np.asarray(mask)
    if m.shape in ((h, w), (n, h, w)) or (c is not None and m.shape == (n, h, w, c)):
        return m.astype(bool, copy=False)
    if m.ndim == 3 and m.shape[:2] == (h, w) and m.shape[2] in (1, 3, 4):
        return m[..., 0].astype(bool, copy=False)
    raise ShapeMismatchError(
        f"the mask has shape {m.shape}; it must be ({h}, {w}) (one for all images), ({n}, {h}, {w}) "
        f"(one per image) or ({n}, {h}, {w}, {c}) (one per sample)"
    )


def masked_median(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median over axis 0 of the non-NaN entries; sorts ``values`` in place.

    Vectorised: one ``sort`` along axis 0 puts the NaNs last; with ``n`` valid entries in a lane
    the median is the mean of the sorted entries ``(n−1)//2`` and ``n//2``.  About 15× faster
    than ``np.nanmedian`` on a 26-image stack.

    Parameters
    ----------
    values : (N, ...) float array, NaN marking invalid samples
        Overwritten (sorted).

    Returns
    -------
    median : (...) float array, 0 where a lane has no valid entry
    count : (...) int array, valid entries per lane
    """
    n_total = values.shape[0]
    count = n_total - np.count_nonzero(np.isnan(values), axis=0)
    values.sort(axis=0)
    lo = np.maximum(count - 1, 0) // 2
    hi = np.minimum(count // 2, n_total - 1)
    a = np.take_along_axis(values, lo[None], axis=0)[0]
    b = np.take_along_axis(values, hi[None], axis=0)[0]
    med = a
    med += b
    med *= 0.5
    med[count == 0] = 0.0
    return med, count


@dataclass
class LogGradientMedians:
    """Per-channel median log-derivatives of an image sequence (the input of the Poisson solve).

    gx : (H, W-1, C) float32, median over t of ``log I[:, 1:] − log I[:, :-1]``
    gy : (H-1, W, C) float32, median over t of ``log I[1:] − log I[:-1]``
    nx : (H, W-1, C) uint16, how many images gave a valid horizontal difference
    ny : (H-1, W, C) uint16, the same for the vertical differences
    count : (H, W, C) uint16, how many images gave a valid sample of each pixel
    sum_log : (C,) float64, the sum of ``log I`` over all valid samples (for normalisation)
    """

    gx: np.ndarray
    gy: np.ndarray
    nx: np.ndarray
    ny: np.ndarray
    count: np.ndarray
    sum_log: np.ndarray


def _block_rows(n: int, w: int, budget_bytes: int = 8 << 20) -> int:
    return int(max(4, min(4096, budget_bytes // max(1, 4 * n * w))))


def median_log_gradients(
    images,
    mask=None,
    *,
    dark: float = 0.0,
    saturation: float | None = None,
    workers: int | None = None,
    progress: ProgressFn | None = None,
) -> LogGradientMedians:
    """Steps 1–3 of Weiss (2001): masked medians of the log-derivatives, per channel.

    Parameters
    ----------
    images : see :func:`as_image_list`
        Linear intensities (radiance, or linearised LDR).  Not modified, not copied whole.
    mask : (H, W), (N, H, W) or (N, H, W, C) bool, optional
        True where a pixel (sample) may be used.
    dark : float
        Samples ``<= dark`` are invalid (zeros: the log of 0).
    saturation : float, optional
        Samples ``>= saturation`` are invalid (clipped highlights); None: no limit (HDR).
    workers : int, optional
        Threads (default: the number of CPUs, at most 8).
    progress : callable, optional
        ``progress(fraction, message)``; may raise :class:`~relightviewer.errors.CancelledError`.
        A step of a longer job passes :func:`relightviewer.progress.sub_range`.

    Returns
    -------
    LogGradientMedians
    """
    ims = as_image_list(images)
    n = len(ims)
    h, w, c = ims[0].shape
    m = as_mask(mask, n, h, w, c)
    if saturation is not None and not saturation > dark:
        raise InputError(f"saturation ({saturation}) must be greater than dark ({dark})")
    gx = np.zeros((h, max(w - 1, 0), c), np.float32)
    gy = np.zeros((max(h - 1, 0), w, c), np.float32)
    nx = np.zeros(gx.shape, np.uint16)
    ny = np.zeros(gy.shape, np.uint16)
    count = np.zeros((h, w, c), np.uint16)
    sum_log = np.zeros((c,), np.float64)
    rows = _block_rows(n, w)
    tasks = [(ch, r0, min(r0 + rows, h)) for ch in range(c) for r0 in range(0, h, rows)]
    partial_sums = np.zeros((len(tasks),), np.float64)

    def work(k: int) -> None:
        ch, r0, r1 = tasks[k]
        r_end = min(r1 + 1, h)  # one extra row for the vertical differences
        nr, own = r_end - r0, r1 - r0
        stack = np.empty((n, nr, w), np.float32)
        for t, im in enumerate(ims):
            stack[t] = im[r0:r_end, :, ch]
        finite = np.isfinite(stack)
        if not finite.all():
            bad = int(np.argmin(finite.reshape(n, -1).all(axis=1)))
            raise InputError(f"image {bad} contains NaN or infinite values (channel {ch}, rows {r0}..{r_end - 1})")
        valid = stack > dark
        if saturation is not None:
            valid &= stack < saturation
        if m is not None:
            valid &= m[r0:r_end] if m.ndim == 2 else (m[:, r0:r_end] if m.ndim == 3 else m[:, r0:r_end, :, ch])
        np.log(stack, out=stack, where=valid)
        stack[~valid] = np.nan
        cnt = np.count_nonzero(valid[:, :own], axis=0)
        count[r0:r1, :, ch] = cnt
        partial_sums[k] = float(np.sum(stack[:, :own], where=valid[:, :own], dtype=np.float64))
        if w > 1:
            d = stack[:, :own, 1:] - stack[:, :own, :-1]
            med, cx = masked_median(d)
            gx[r0:r1, :, ch] = med
            nx[r0:r1, :, ch] = cx
            del d
        if nr > 1:
            d = stack[:, 1:nr] - stack[:, : nr - 1]
            med, cy = masked_median(d)
            gy[r0 : r0 + nr - 1, :, ch] = med
            ny[r0 : r0 + nr - 1, :, ch] = cy

    nworkers = workers if workers is not None else min(8, os.cpu_count() or 1)
    report(progress, 0.0, "median log-derivatives")
    if nworkers <= 1 or len(tasks) == 1:
        for k in range(len(tasks)):
            work(k)
            report(progress, (k + 1) / len(tasks), "median log-derivatives")
    else:
        with ThreadPoolExecutor(max_workers=nworkers) as pool:
            pending = {pool.submit(work, k) for k in range(len(tasks))}
            done_count = 0
            try:
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in done:
                        f.result()
                    done_count += len(done)
                    report(progress, done_count / len(tasks), "median log-derivatives")
            except BaseException:
                for f in pending:
                    f.cancel()
                raise
    for k, (ch, _, _) in enumerate(tasks):
        sum_log[ch] += partial_sums[k]
    return LogGradientMedians(gx=gx, gy=gy, nx=nx, ny=ny, count=count, sum_log=sum_log)


def _percentile(values: np.ndarray, q: float) -> float:
    if values.size == 0:
        return float("nan")
    return float(np.percentile(values, q))


def normalize_log_reflectance(
    log_r: np.ndarray,
    medians: LogGradientMedians,
    *,
    normalize: str = "percentile",
    albedo: float = 0.8,
    percentile: float = 99.0,
) -> np.ndarray:
    """Per-channel additive constants for ``log R`` by one of :data:`NORMALIZATIONS`.

    Parameters
    ----------
    log_r : (H, W, C) float64
        Zero-mean solution per channel.
    medians : LogGradientMedians
        For the valid-sample counts and the sum of ``log I``.
    normalize, albedo, percentile
        See :data:`NORMALIZATIONS`.

    Returns
    -------
    (C,) float64
        The constants to add to ``log_r`` (``R = exp(log_r + offsets)``).
    """
    if normalize not in NORMALIZATIONS:
        raise InputError(f"unknown normalisation {normalize!r}; choose one of {', '.join(NORMALIZATIONS)}")
    if not (np.isfinite(albedo) and albedo > 0):
        raise InputError(f"albedo must be a positive number, got {albedo}")
    if not 0.0 <= percentile <= 100.0:
        raise InputError(f"percentile must be within 0..100, got {percentile}")
    c = log_r.shape[2]
    offsets = np.zeros((c,), np.float64)
    if normalize == "none":
        return offsets
    covered = medians.count.min(axis=2) > 0
    if normalize in ("input", "percentile"):
        for ch in range(c):
            cnt = medians.count[..., ch].astype(np.float64)
            total = cnt.sum()
            offsets[ch] = (medians.sum_log[ch] - float(np.sum(cnt * log_r[..., ch]))) / total
        if normalize == "input":
            return offsets
        rgb = np.exp(log_r[covered] + offsets)  # (K, C)
        weights = np.asarray(LUMINANCE_WEIGHTS if c == 3 else [1.0 / c] * c, np.float64)
        lum = rgb @ weights
        ref = _percentile(lum, percentile)
        return offsets + (np.log(albedo) - np.log(ref))
    # white
    for ch in range(c):
        ref = _percentile(log_r[covered, ch], percentile)
        offsets[ch] = np.log(albedo) - ref
    return offsets


@dataclass
class ReflectanceResult:
    """The output of :func:`weiss_reflectance`.

    Attributes
    ----------
    reflectance : (H, W, C) float32
        ``R``, positive and finite, scaled by the normalisation rule.
    coverage : (H, W) uint16
        In how many images each pixel was usable in every channel (0: filled from its surroundings).
    offsets : (C,) float64
        The per-channel constants added to the zero-mean ``log R`` (``R = exp(log_r + offsets)``).
    normalize : str
        The rule used (see :data:`NORMALIZATIONS`), with ``albedo`` and ``percentile``.
    method : str
        ``"weiss2001"``, or ``"median"`` / ``"max"`` for the naive baselines.
    images : list of (H, W, C) arrays, or None
        The inputs (references, not copies) for :meth:`illumination`.
    """

    reflectance: np.ndarray
    coverage: np.ndarray
    offsets: np.ndarray
    normalize: str = "percentile"
    albedo: float = 0.8
    percentile: float = 99.0
    method: str = "weiss2001"
    images: list | None = field(default=None, repr=False)

    @property
    def n_images(self) -> int:
        return 0 if self.images is None else len(self.images)

    def illumination(self, index: int) -> np.ndarray:
        """The illumination image ``L_t = I_t / R`` of input ``index``, ``(H, W, C) float32``.

        ``L_t · R`` reproduces the input exactly (up to float32 rounding); where ``I_t`` was
        unusable (zero, clipped, masked) ``L_t`` is still the plain ratio; 0 where ``R`` is 0
        (possible only for the naive baselines).
        """
        if self.images is None:
            raise InputError("the input images were not kept; pass keep_images=True to compute illumination")
        if not -len(self.images) <= index < len(self.images):
            raise IndexError(f"illumination index {index} out of range for {len(self.images)} images")
        im = np.asarray(self.images[index], dtype=np.float32)
        if im.ndim == 2:
            im = im[..., None]
        out = np.zeros(np.broadcast_shapes(im.shape, self.reflectance.shape), np.float32)
        np.divide(im, self.reflectance, out=out, where=self.reflectance > 0)
        return out

    def iter_illumination(self) -> Iterator[np.ndarray]:
        """``L_t`` for every input in order, computed one at a time (memory-lean)."""
        for t in range(self.n_images):
            yield self.illumination(t)


def weiss_reflectance(
    images,
    mask=None,
    *,
    normalize: str = "percentile",
    albedo: float = 0.8,
    percentile: float = 99.0,
    dark: float = 0.0,
    saturation: float | None = None,
    fill_weight: float = FILL_WEIGHT,
    keep_images: bool = True,
    workers: int | None = None,
    progress: ProgressFn | None = None,
) -> ReflectanceResult:
    """Weiss (2001) reflectance ``R`` of an image sequence ``I_t = R · L_t``.

    Parameters
    ----------
    images : (N, H, W, C) array or sequence of (H, W, C) / (H, W) arrays, N >= 2
        Linear intensities of one fixed view under changing light: HDR radiance maps, or LDR
        codes after linearisation (see :mod:`relightviewer.intrinsic.linearize`).  Any real
        dtype; float32 inputs are read in place, never copied whole.
    mask : (H, W), (N, H, W) or (N, H, W, C) bool, optional
        True where a pixel may be used (per image with the 3-D form, e.g. to cut out a passer-by;
        per sample with the 4-D form, e.g. the clipped channels of LDR codes).
    normalize : {"percentile", "white", "input", "none"}
        The rule fixing each channel's free constant; see :data:`NORMALIZATIONS`.
    albedo : float
        The reflectance the ``percentile``-th percentile maps to (``"percentile"``, ``"white"``).
    percentile : float
        In [0, 100].
    dark : float
        Samples ``<= dark`` are excluded from the medians (default: zeros and negatives).
    saturation : float, optional
        Samples ``>= saturation`` are excluded (clipped highlights of LDR inputs: 1.0 for codes
        scaled to [0, 1]); None for HDR inputs.
    fill_weight : float
        Weight of the (zero-target) difference equations that no image constrains.
    keep_images : bool
        Keep references to the inputs in the result for :meth:`ReflectanceResult.illumination`.
    workers : int, optional
        Threads for the median step and the FFTs.
    progress : callable, optional
        ``progress(fraction, message)``; may raise ``CancelledError`` to stop.

    Returns
    -------
    ReflectanceResult

    Raises
    ------
    InputError
        Fewer than 2 images, bad options, non-finite samples, or no usable pixel at all.
    ShapeMismatchError
        Images or the mask of different sizes.

    Examples
    --------
    >>> from relightviewer.intrinsic.synthetic import synthetic_wall
    >>> seq = synthetic_wall(48, 64, n_images=8, seed=1)
    >>> res = weiss_reflectance(seq.images)
    >>> res.reflectance.shape, res.reflectance.dtype.name
    ((48, 64, 3), 'float32')
    """
    ims = as_image_list(images)
    h, w, c = ims[0].shape
    if not fill_weight > 0:
        raise InputError(f"fill_weight must be positive, got {fill_weight}")
    med = median_log_gradients(
        ims, mask, dark=dark, saturation=saturation, workers=workers, progress=sub_range(progress, 0.0, 0.8)
    )
    for ch in range(c):
        if not np.any(med.count[..., ch] > 0):
            raise InputError(
                f"no usable pixel{f' in channel {ch}' if c > 1 else ''}: every sample is zero/dark, saturated "
                f"or masked out in every image (dark={dark}, saturation={saturation})"
            )
    log_r = np.empty((h, w, c), np.float64)
    fft_workers = workers if workers is not None else -1
    for ch in range(c):
        report(progress, 0.8 + 0.15 * ch / c, f"Poisson solve, channel {ch + 1}/{c}")
        ux = med.nx[..., ch] == 0
        uy = med.ny[..., ch] == 0
        if ux.any() or uy.any():
            wx = np.where(ux, fill_weight, 1.0)
            wy = np.where(uy, fill_weight, 1.0)
            log_r[..., ch] = integrate_gradients(med.gx[..., ch], med.gy[..., ch], wx, wy, workers=fft_workers)
        else:
            log_r[..., ch] = integrate_gradients(med.gx[..., ch], med.gy[..., ch], workers=fft_workers)
    report(progress, 0.95, "normalising")
    offsets = normalize_log_reflectance(log_r, med, normalize=normalize, albedo=albedo, percentile=percentile)
    log_r += offsets
    refl = np.exp(log_r).astype(np.float32)
    del log_r
    if not np.all(np.isfinite(refl)) or not np.all(refl > 0):
        # exp() of a finite log only leaves (0, inf) for absurd dynamic ranges (> e^88).
        raise InputError("the reflectance overflows float32: the inputs span more than 10^38 in intensity")
    report(progress, 1.0, "reflectance done")
    return ReflectanceResult(
        reflectance=refl,
        coverage=med.count.min(axis=2),
        offsets=offsets,
        normalize=normalize,
        albedo=float(albedo),
        percentile=float(percentile),
        method="weiss2001",
        images=ims if keep_images else None,
    )
