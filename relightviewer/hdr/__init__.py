"""HDR radiance maps from bracketed exposures.

Front door (methods chosen by name)::

    from relightviewer.hdr import recover_response, merge_exposures
    curve = recover_response(images, times)                  # Debevec & Malik 1997
    result = merge_exposures(images, times, response=curve)  # result.radiance: (H, W, 3) float32
    result = merge_exposures(images, times, method="robertson2003")

``images`` are P ≥ 2 exposures of the same size, channel count and bit depth: ``(H, W, 3)`` or
``(H, W)`` uint8/uint16 code arrays, :class:`relightviewer.imageio.LdrImage` objects or file paths;
``times`` are seconds (or None to use EXIF).  16-bit input is binned to ``n_bins`` codes for the
response fit and merged with the curve interpolated to every 16-bit code.

Modules: :mod:`.debevec1997`, :mod:`.robertson2003` (response solvers), :mod:`.merge` (the
chunked lookup-table merge), :mod:`.weights`, :mod:`.sampling`, :mod:`.align_mtb` (Ward 2003),
:mod:`.times` (list files, EXIF, checks), :mod:`.response` (curve, CSV, plot),
:mod:`.synthetic` (stacks with a known answer).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from relightviewer.errors import InputError
from relightviewer.hdr.align_mtb import apply_shifts, mtb_shifts
from relightviewer.hdr.debevec1997 import DEFAULT_SMOOTHNESS, debevec_merge_luts, solve_response_debevec
from relightviewer.hdr.merge import DEFAULT_CHUNK_PIXELS, MergeCounts, lut_merge
from relightviewer.hdr.response import (
    MonotonicityReport,
    ResponseCurve,
    bin_centres,
    bin_codes,
    load_response_csv,
    plot_response,
    save_response_csv,
)
from relightviewer.hdr.robertson2003 import robertson_merge_luts, solve_response_robertson
from relightviewer.hdr.sampling import gather_samples, select_samples
from relightviewer.hdr.stack import ExposureStack, as_stack
from relightviewer.hdr.times import HdrWarning, read_exposure_list, times_for_files
from relightviewer.hdr.weights import get_weights, noise_weights
from relightviewer.progress import ProgressFn, report

__all__ = [
    "METHODS",
    "recover_response",
    "merge_exposures",
    "MergeResult",
    "MergeCounts",
    "ResponseCurve",
    "MonotonicityReport",
    "ExposureStack",
    "as_stack",
    "save_response_csv",
    "load_response_csv",
    "plot_response",
    "read_exposure_list",
    "times_for_files",
    "HdrWarning",
    "grey_patch_gains",
    "merge_weights",
    "align_stack",
]

#: Response-recovery / merge methods by name, with their default weighting.
METHODS = {"debevec1997": "hat", "robertson2003": "gaussian"}


def _method(method: str) -> str:
    if method not in METHODS:
        raise InputError(f"unknown HDR method {method!r}; choose one of {', '.join(METHODS)}")
    return method


def _fit_size(stack: ExposureStack, n_bins: int) -> int:
    """Number of codes the response fit solves for: 256 for 8-bit input, ``n_bins`` for 16-bit."""
    if stack.bit_depth == 8:
        return 256
    n_bins = int(n_bins)
    if n_bins < 16 or n_bins > 65536 or n_bins & (n_bins - 1):
        raise InputError(f"the bin count for 16-bit input must be a power of two in 16..65536, got {n_bins}")
    return n_bins


def align_stack(stack: ExposureStack, progress: ProgressFn | None = None, max_shift: int = 64):
    """Ward-align a stack (translation) and crop it to the common area.

    Returns ``(aligned stack, shifts (P, 2), crop box (y0, y1, x0, x1))``.
    """
    shifts = mtb_shifts(stack.codes, max_shift=max_shift, progress=progress)
    codes, box = apply_shifts(stack.codes, shifts)
    return ExposureStack(codes, stack.times, stack.bit_depth, stack.names), shifts, box


def recover_response(
    images,
    times=None,
    method: str = "debevec1997",
    *,
    n_samples: int = 4096,
    smoothness: float = DEFAULT_SMOOTHNESS,
    weights: str | np.ndarray | None = None,
    mask=None,
    exclude_color=None,
    n_bins: int = 256,
    solver: str = "schur",
    grey_patch=None,
    align: bool = False,
    monotone: bool = True,
    progress: ProgressFn | None = None,
) -> ResponseCurve:
    """Recover the camera's log response ``g(z)`` per channel.

    Parameters
    ----------
    images, times : see the module docstring (P ≥ 2 exposures)
    method : ``"debevec1997"`` (sparse least squares) or ``"robertson2003"`` (iterative)
    n_samples : pixels sampled (flat regions, spread over image and brightness)
    smoothness : λ of Debevec's smoothness term (scale-free; ignored by Robertson)
    weights : ``"hat"``, ``"gaussian"``, ``"uniform"`` or an array (default: the method's own)
    mask : (H, W) bool, True = never sample here
    exclude_color : (R, G, B) codes never sampled (e.g. ``(0, 0, 255)`` for Debevec's blue borders)
    n_bins : code bins for 16-bit input (power of two)
    solver : Debevec only: ``"schur"`` (default), ``"spsolve"``, ``"lsqr"``
    grey_patch : ``(x0, y0, x1, y1)`` pixel box of a grey object; the channels are scaled so it
        comes out neutral.  Default: neutral balance ``g(z_mid) = 0`` in every channel.
    align : Ward-align the exposures first
    monotone : Debevec only: if the curve is not monotone, double λ (up to 5 times) until it is;
        ``info["smoothness"]`` holds the λ used and ``info["smoothness_raised"]`` the doublings

    Returns
    -------
    ResponseCurve (``info`` holds samples used, residuals, monotonicity)
    """
    method = _method(method)
    stack = images if isinstance(images, ExposureStack) else as_stack(images, times)
    if align:
        stack, _, box = align_stack(stack)
        if mask is not None:
            mask = np.asarray(mask)[box[0] : box[1], box[2] : box[3]]
    return _recover(stack, method, n_samples, smoothness, weights, mask, exclude_color, n_bins, solver,
                    grey_patch, progress, monotone)[0]


def _samples(stack, n, n_samples, mask, exclude_color, empty_ok=False):
    ys, xs = select_samples(stack.codes, n_samples, mask=mask, exclude_color=exclude_color,
                            bit_depth=stack.bit_depth, empty_ok=empty_ok)
    samples = gather_samples(stack.codes, ys, xs)
    if stack.bit_depth == 16 and n != 65536:
        samples = bin_codes(samples, 16, n)
    return samples


def _recover(stack, method, n_samples, smoothness, weights, mask, exclude_color, n_bins, solver, grey_patch,
             progress, monotone=True):
    """(curve, samples (N, P, 3) fit codes)."""
    n = _fit_size(stack, n_bins)
    report(progress, 0.0, "sampling pixels")
    samples = _samples(stack, n, n_samples, mask, exclude_color)
    n_used = samples.shape[0]
    wname = weights if weights is not None and not _is_noise(weights) else METHODS[method]
    report(progress, 0.3, f"solving ({method}, {n_used} samples)")
    if method == "debevec1997":
        g, info = solve_response_debevec(samples, np.log(stack.times), n, smoothness, wname, solver,
                                         monotone=monotone)
    else:
        g, info = solve_response_robertson(samples, stack.times, n, wname)
        if not all(info["converged"]):
            warnings.warn(
                f"Robertson iteration stopped after {max(info['iterations'])} iterations before converging; "
                "the curve may be rough (try more samples or method debevec1997)", HdrWarning, stacklevel=3,
            )
    info.update(method=method, n_samples=int(n_used), weights=wname if isinstance(wname, str) else "custom")
    curve = ResponseCurve(bin_centres(n, stack.bit_depth), g, stack.bit_depth, method, info)
    if grey_patch is not None:
        gains = grey_patch_gains(stack, curve, grey_patch, method=method, samples=samples)
        curve = curve.balanced(gains)
    curve.info["monotonicity"] = str(curve.monotonicity())
    report(progress, 1.0, "response recovered")
    return curve, samples


def _is_noise(weights) -> bool:
    return isinstance(weights, str) and weights == "noise"


def merge_weights(stack: ExposureStack, curve: ResponseCurve, method: str = "debevec1997", weights=None,
                  samples=None, n_samples: int = 4096) -> np.ndarray:
    """The merge weights at every input code, ``(2**bit_depth, 3) float64``.

    Default for ``debevec1997``: ``"noise"``, inverse-variance weights estimated from the stack
    (:func:`relightviewer.hdr.weights.noise_weights`); for ``robertson2003``: ``"gaussian"``.
    Any name of :data:`relightviewer.hdr.weights.WEIGHT_NAMES` or an array also works.
    """
    N = 2**stack.bit_depth
    if weights is None:
        weights = "noise" if method == "debevec1997" else METHODS[method]
    n = curve.n_codes
    if _is_noise(weights) and stack.bit_depth == 16 and (n & (n - 1) or n < 16):
        weights = "hat"  # binned noise statistics need power-of-two bins (a hand-made curve may not have them)
    if _is_noise(weights):
        if method != "debevec1997":
            raise InputError("noise weights are estimated for the log-domain merge; use method debevec1997")
        # residual statistics need many samples per code: at most 1024 bins for 16-bit input
        nw = n if stack.bit_depth == 8 else min(n, 1024)
        if samples is None or (stack.bit_depth == 16 and nw != n):
            # a stack clipped in every exposure has no samples: the estimate keeps the hat weights
            samples = _samples(stack, nw, n_samples, None, None, empty_ok=True)
        if samples.size and samples.max() >= nw:
            raise InputError(f"the response curve has {n} codes but the stack shows codes up to {samples.max()}")
        g_w = curve.g if nw == n else curve.lut(nw)
        w = noise_weights(samples, g_w, np.log(stack.times))
        if nw != N:
            x = bin_centres(N, stack.bit_depth)
            w = np.stack([np.interp(x, bin_centres(nw, stack.bit_depth), w[:, c]) for c in range(3)], axis=1)
            w[0] = w[-1] = 0.0
        return w
    if not isinstance(weights, str) and np.ndim(weights) == 2:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (N, 3):
            raise InputError(f"per-channel merge weights must have shape ({N}, 3), got {w.shape}")
        return w
    w = get_weights(weights, N)
    return np.repeat(w[:, None], 3, axis=1)


def grey_patch_gains(stack: ExposureStack, curve: ResponseCurve, box, method: str = "debevec1997",
                     weights=None, samples=None) -> np.ndarray:
    """Per-channel gains that make the mean radiance inside ``box = (x0, y0, x1, y1)`` grey.

    Green keeps its level.  Returns ``(3,) float64``.
    """
    h, w = stack.shape
    try:
        x0, y0, x1, y1 = (int(v) for v in box)
    except (TypeError, ValueError):
        raise InputError(f"a grey patch is four pixel coordinates x0,y0,x1,y1, got {box!r}") from None
    x0, x1 = max(0, min(x0, x1)), min(w, max(x0, x1))
    y0, y1 = max(0, min(y0, y1)), min(h, max(y0, y1))
    if x1 <= x0 or y1 <= y0:
        raise InputError(f"the grey patch {tuple(box)} lies outside the {w}x{h} image or is empty")
    w = merge_weights(stack, curve, method, weights, samples)
    rad, _ = _merge(stack.crop(y0, y1, x0, x1), curve, method, w, DEFAULT_CHUNK_PIXELS, None)
    mean = rad.reshape(-1, 3).astype(np.float64).mean(axis=0)
    if not np.all(mean > 0):
        raise InputError(f"the grey patch {tuple(box)} has no usable radiance in some channel")
    return mean[1] / mean


@dataclass
class MergeResult:
    """What :func:`merge_exposures` returns.

    radiance : (H, W, 3) float32, relative linear radiance (cropped when aligned)
    response : the curve used
    saturated, black : pixels (any channel) clipped white / black in every exposure
    shifts : (P, 2) alignment shifts ``(dy, dx)`` or None
    crop : (y0, y1, x0, x1) of the aligned area, or None
    ghosted : pixels where deghosting left an exposure out, or None without deghosting
    """

    radiance: np.ndarray
    response: ResponseCurve
    saturated: int = 0
    black: int = 0
    shifts: np.ndarray | None = None
    crop: tuple | None = None
    info: dict = field(default_factory=dict)
    #: pixels where deghosting left an exposure out (None: no deghosting asked)
    ghosted: int | None = None

    def summary(self) -> str:
        n = self.radiance.shape[0] * self.radiance.shape[1]
        r = self.radiance
        lum = r[..., 0] + r[..., 1]  # = r.mean(axis=2) bit for bit, ~10x faster than the reduction over 3
        lum += r[..., 2]
        lum /= 3
        pos = lum[lum > 0]
        rng = f"{pos.min():.4g} .. {pos.max():.4g}" if pos.size else "empty"
        return (
            f"{self.radiance.shape[1]}x{self.radiance.shape[0]} radiance, range {rng}; "
            f"{self.saturated} pixel(s) ({100 * self.saturated / n:.2f}%) saturated and {self.black} "
            f"({100 * self.black / n:.2f}%) black in every exposure"
            + ("" if self.ghosted is None else f"; deghosted {self.ghosted} pixel(s) ({100 * self.ghosted / n:.2f}%)")
        )


def _merge(stack, curve, method, weights, chunk_pixels, progress, deghost=None):
    bits = stack.bit_depth
    if curve.bit_depth != bits:
        from relightviewer.errors import ShapeMismatchError

        raise ShapeMismatchError(f"the response curve is for {curve.bit_depth}-bit images, these are {bits}-bit")
    N = 2**bits
    g = curve.lut(N)
    w = weights
    t = stack.times
    s, l_ = int(np.argmin(t)), int(np.argmax(t))
    if method == "debevec1997":
        num, den = debevec_merge_luts(g, t, w)
        fb_s, fb_l, log_domain = g - np.log(t[s]), g - np.log(t[l_]), True
    else:
        num, den = robertson_merge_luts(g, t, w)
        fb_s, fb_l, log_domain = np.exp(g) / t[s], np.exp(g) / t[l_], False
    return lut_merge(stack.codes, num, den, fb_s, fb_l, t, log_domain, N - 1, chunk_pixels, progress,
                     deghost=deghost)


def merge_exposures(
    images,
    times=None,
    method: str = "debevec1997",
    *,
    response: ResponseCurve | None = None,
    weights: str | np.ndarray | None = None,
    align: bool = False,
    mask=None,
    exclude_color=None,
    grey_patch=None,
    chunk_pixels: int = DEFAULT_CHUNK_PIXELS,
    progress: ProgressFn | None = None,
    deghost: float | None = None,
    **response_options,
) -> MergeResult:
    """Merge a bracket into a radiance map.

    ``ln E = Σ w(Z)(g(Z) − ln Δt) / Σ w(Z)`` (Debevec) or ``E = Σ w Δt I(Z) / Σ w Δt²``
    (Robertson), with the response recovered first when ``response`` is None (keyword options as
    in :func:`recover_response`; ``mask``/``exclude_color`` steer its sampling).  Clipped pixels
    with zero weight everywhere take the shortest (white) or longest (black) exposure's value and
    are counted.  Pure key-colour pixels such as ``(0, 0, 255)`` have zero weight in every channel
    with the default weights, so they never contribute.

    Parameters
    ----------
    images, times : see the module docstring (P ≥ 2 exposures)
    method : ``"debevec1997"`` or ``"robertson2003"``
    response : a curve to use (e.g. :func:`load_response_csv`); recovered from the stack when None
    weights : merge weighting: ``"noise"`` (default for Debevec: inverse variance estimated from the
        stack), ``"hat"``, ``"gaussian"`` (Robertson's default), ``"uniform"``, an ``(N,)`` or
        ``(N, 3)`` array over all input codes.  The response fit always uses the method's own.
    align : Ward MTB alignment (translation); the result is cropped to the common area
    mask, exclude_color : pixels never sampled for the response fit
    grey_patch : ``(x0, y0, x1, y1)``: scale the channels so this box comes out grey
    chunk_pixels : pixels per row chunk of the merge (memory ~ a few chunk copies)
    deghost : stops: leave out, per pixel, the exposures whose radiance differs from the middle
        exposure's by more than this (moving people, leaves; :func:`relightviewer.hdr.merge.lut_merge`);
        None: no deghosting.  ``MergeResult.ghosted`` counts the pixels it changed.
    progress : ``progress(fraction, message)`` callback; may raise CancelledError
    **response_options : ``n_samples``, ``smoothness``, ``n_bins``, ``solver``, ``monotone`` as in
        :func:`recover_response`

    Returns
    -------
    MergeResult (``radiance``: (H, W, 3) float32, finite and > 0)
    """
    if deghost is not None and not (np.isfinite(deghost) and deghost > 0):  # before any work
        raise InputError(f"deghost must be a positive number of stops, got {deghost}")
    method = _method(method)
    stack = images if isinstance(images, ExposureStack) else as_stack(images, times)
    shifts = box = None
    if align:
        stack, shifts, box = align_stack(stack, progress=None)
        if mask is not None:
            mask = np.asarray(mask)[box[0] : box[1], box[2] : box[3]]
    n_samples = response_options.pop("n_samples", 4096)
    samples = None
    if stack.raw is not None:  # linear 16-bit camera RGB: no response to recover
        from relightviewer.hdr.raw import linear_response, linear_weights

        if response is not None:
            raise InputError("a camera RAW bracket is linear data: it is merged without a response curve")
        response, method = linear_response(), "debevec1997"
        weights = linear_weights() if weights is None else weights
        response_options = {k: v for k, v in response_options.items() if k not in ("smoothness", "n_bins")}
    if response is None:
        sub = None if progress is None else (lambda f, m: progress(0.3 * f, m))
        # ``weights`` are the merge's; the fit uses the method's own weighting
        response, samples = _recover(stack, method, n_samples,
                                     response_options.pop("smoothness", DEFAULT_SMOOTHNESS), None, mask,
                                     exclude_color, response_options.pop("n_bins", 256),
                                     response_options.pop("solver", "schur"), None, sub,
                                     response_options.pop("monotone", True))
    if response_options:
        raise InputError(f"unknown option(s) {', '.join(sorted(response_options))}")
    w = merge_weights(stack, response, method, weights, samples, n_samples)
    if grey_patch is not None:
        response = response.balanced(grey_patch_gains(stack, response, grey_patch, method, w))
    sub = None if progress is None else (lambda f, m: progress(0.3 + 0.7 * f, m))
    rad, counts = _merge(stack, response, method, w, chunk_pixels, sub, deghost)
    info = {"times": stack.times.tolist(), "names": stack.names, "method": method}
    if stack.raw is not None:
        from relightviewer.hdr.raw import camera_to_srgb

        gains, rgb_cam = stack.raw
        # a grey patch has balanced the channels already; else the camera's white balance
        gains = np.ones(3) if grey_patch is not None else gains
        rad, clipped = camera_to_srgb(rad, gains, rgb_cam)
        info["raw"] = {"wb_gains": np.asarray(gains).tolist(), "out_of_gamut": clipped,
                       "from_grey_patch": grey_patch is not None}  # fmt: skip
    return MergeResult(rad, response, counts.saturated, counts.black, shifts, box, info,
                       ghosted=counts.ghosted if deghost is not None else None)


