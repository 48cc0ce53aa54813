"""HDR fisheye probes: merge each lens's exposure set, then stitch.

Order chosen: **merge per lens first, then stitch** (not stitch each exposure, then merge).

- The merge (:func:`relightviewer.hdr.merge_exposures`) works on the camera's integer codes
  through the response curve and needs to know which codes are clipped.  Stitching resamples:
  a bilinear mix of a clipped and an unclipped code is an unclipped-looking code of the wrong
  value, and interpolating codes is interpolating in the camera's non-linear space.  Merging
  first keeps both facts exact; the resampling then happens once, in linear radiance, where it
  is physically meaningful.
- Stitching once instead of once per exposure is P times cheaper, and the rotation refinement
  and colour equalisation see the full dynamic range (no clipped seam regions).
- Both lenses are one camera: the response curve is recovered once from both lenses' pixels
  (each exposure is laid out as FRONT | BACK side by side, so the merge sees one stack), and
  both halves are merged with it.  A dual-fisheye frame is that layout already.
"""

from __future__ import annotations

import numpy as np

from relightviewer.errors import InputError, OptionError, ShapeMismatchError
from relightviewer.progress import ProgressFn

__all__ = ["merge_fisheye_exposures", "merge_dual_exposures"]


def _codes(images) -> list[np.ndarray]:
    from relightviewer.imageio import LdrImage, read_ldr

    out = []
    for im in images:
        if isinstance(im, LdrImage):
            out.append(im.codes)
        elif isinstance(im, np.ndarray):
            if im.dtype.kind != "u":
                raise InputError(f"HDR merging needs integer camera codes (uint8/uint16), not {im.dtype} arrays")
            out.append(im)
        else:
            out.append(read_ldr(im).codes)
    return out


def _exif_times(images):
    from relightviewer.imageio import LdrImage, read_ldr

    times = []
    for im in images:
        if isinstance(im, LdrImage):
            times.append(im.exposure_time)
        elif isinstance(im, np.ndarray):
            times.append(None)
        else:
            times.append(read_ldr(im).exposure_time)
    if any(t is None for t in times):
        raise OptionError("exposure times are needed for an HDR merge: give {times} (the files carry no EXIF times)",
                          times="them")
    return times


def merge_dual_exposures(frames, times=None, method: str = "debevec1997", progress: ProgressFn | None = None, **kw):
    """Merge a bracket of dual-fisheye frames into one radiance frame.

    Returns the :class:`relightviewer.hdr.MergeResult` (``.radiance`` is ``(H, W, 3) float32``).
    """
    from relightviewer.hdr import merge_exposures

    frames = list(frames)
    if times is None:
        times = _exif_times(frames)
    return merge_exposures(frames, times, method=method, progress=progress, **kw)


def merge_fisheye_exposures(
    front_images,
    back_images,
    times=None,
    method: str = "debevec1997",
    progress: ProgressFn | None = None,
    **kw,
):
    """Merge the exposure sets of two lenses with one response curve.

    Parameters
    ----------
    front_images, back_images : sequences of P images
        File paths, :class:`~relightviewer.imageio.LdrImage` or integer code arrays; exposure
        ``i`` of both lenses was taken with ``times[i]``.
    times : (P,) seconds, optional
        Default: the files' EXIF exposure times.
    method : str
        :data:`relightviewer.hdr.METHODS` name.
    kw
        Passed to :func:`relightviewer.hdr.merge_exposures`.

    Returns
    -------
    front, back : (H, W, 3) float32 radiance of each lens
    result : MergeResult of the side-by-side merge (response curve, clipped-pixel counts)
    """
    from relightviewer.hdr import merge_exposures

    front_images, back_images = list(front_images), list(back_images)
    if len(front_images) != len(back_images):
        raise InputError(
            f"the two lenses need the same exposures: {len(front_images)} front and {len(back_images)} back images"
        )
    if len(front_images) < 2:
        raise InputError("an HDR merge needs at least two exposures per lens")
    if times is None:
        times = _exif_times(front_images)
    fc, bc = _codes(front_images), _codes(back_images)
    h, w = fc[0].shape[:2]
    for i, (f, b) in enumerate(zip(fc, bc)):
        if f.shape != fc[0].shape or b.shape != fc[0].shape or f.dtype != b.dtype:
            raise ShapeMismatchError(
                f"exposure {i + 1}: front {f.shape[1]}×{f.shape[0]} {f.dtype} and back {b.shape[1]}×{b.shape[0]} "
                f"{b.dtype} must match each other and the first front image ({w}×{h} {fc[0].dtype})"
            )
    stack = [np.concatenate([f, b], axis=1) for f, b in zip(fc, bc)]
    result = merge_exposures(stack, times, method=method, progress=progress, **kw)
    rad = result.radiance
    return rad[:, :w], rad[:, w:], result
