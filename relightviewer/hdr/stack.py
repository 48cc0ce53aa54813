"""Validation of a bracketed exposure stack: the one place that turns user input into arrays.

Every public HDR function goes through :func:`as_stack`, so bad input fails the same way
everywhere: :class:`ShapeMismatchError` for images that differ in size, channel count or bit
depth, :class:`InputError` for a single exposure, missing or bad exposure times.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.hdr.times import check_brightness_order, check_times, exif_exposures

__all__ = ["ExposureStack", "as_stack"]


@dataclass
class ExposureStack:
    """A checked bracket.

    codes : list of P arrays (H, W, 3), all uint8 or all uint16 (C-contiguous)
    times : (P,) float64 seconds (equivalent seconds when aperture or ISO vary: see
        :func:`~relightviewer.hdr.times.exif_exposures`)
    bit_depth : 8 or 16
    names : list of P str (file names or ``"exposure i"``) for messages
    note : how the exposures were found, for messages ("" for plain times)
    raw : None, or ``(wb_gains (3,), rgb_cam (3, 3))`` for a bracket of linear camera-RGB RAW
        codes (:mod:`relightviewer.hdr.raw`): no response to recover
    """

    codes: list
    times: np.ndarray
    bit_depth: int
    names: list
    note: str = ""
    raw: tuple | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.codes[0].shape[:2]

    @property
    def n_exposures(self) -> int:
        return len(self.codes)

    def crop(self, y0: int, y1: int, x0: int, x1: int) -> ExposureStack:
        return ExposureStack([c[y0:y1, x0:x1] for c in self.codes], self.times, self.bit_depth, self.names,
                             self.note, self.raw)


def _one(image, index: int):
    """(codes, bit_depth, (exposure_time, f_number, iso) from EXIF or Nones, name, raw) of one
    input; ``raw``: ``(wb_gains, rgb_cam)`` of a :class:`~relightviewer.hdr.raw.RawImage`, else None."""
    from relightviewer.hdr.raw import RawImage, is_raw, read_raw
    from relightviewer.imageio import LdrImage, read_ldr

    name = f"exposure {index}"
    if isinstance(image, (str, Path)):
        name = str(image)
        image = read_raw(image) if is_raw(image) else read_ldr(image)
    if isinstance(image, LdrImage | RawImage):
        exif = (image.exposure_time, image.f_number, image.iso)
        raw = (image.wb_gains, image.rgb_cam) if isinstance(image, RawImage) else None
        return np.ascontiguousarray(image.codes), image.bit_depth, exif, name, raw
    arr = np.asarray(image)
    if arr.dtype == np.uint8:
        depth = 8
    elif arr.dtype == np.uint16:
        depth = 16
    elif arr.dtype.kind in "iu":
        raise InputError(f"{name}: integer codes must be uint8 or uint16, got {arr.dtype}")
    else:
        raise InputError(
            f"{name}: give integer codes (uint8/uint16, e.g. LdrImage.codes), not {arr.dtype} data"
        )
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3):
        raise ShapeMismatchError(f"{name}: expected an (H, W) or (H, W, 3) image, got shape {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InputError(f"{name}: empty image of shape {arr.shape}")
    return arr, depth, (None, None, None), name, None


def as_stack(images, times=None, names=None, check_order: bool = True) -> ExposureStack:
    """Check and normalise a bracket.

    Parameters
    ----------
    images : sequence of (H, W, 3) or (H, W) uint8/uint16 arrays, LdrImage, RawImage or file paths
        (RAW suffixes are read by :func:`relightviewer.hdr.raw.read_raw`)
    times : (P,) seconds, or None to use each image's EXIF time × aperture × ISO
        (:func:`~relightviewer.hdr.times.exif_exposures`)
    names : names for messages (default: file names or ``"exposure i"``)
    check_order : warn (:class:`HdrWarning`) when brightness does not follow the times

    Returns
    -------
    ExposureStack
    """
    images = list(images)
    if len(images) < 2:
        raise InputError(
            f"an HDR merge needs at least two exposures, got {len(images)}"
            + (f" ({_one(images[0], 0)[3]})" if images else "")
        )
    parsed = [_one(im, i) for i, im in enumerate(images)]
    codes = [p[0] for p in parsed]
    names = list(names) if names is not None else [p[3] for p in parsed]
    if len(names) != len(codes):
        raise InputError(f"got {len(names)} names for {len(codes)} images")
    ref = codes[0]
    for c, p, n in zip(codes[1:], parsed[1:], names[1:]):
        if c.shape[:2] != ref.shape[:2]:
            raise ShapeMismatchError(
                f"{n}: size {c.shape[1]}x{c.shape[0]} differs from {names[0]} ({ref.shape[1]}x{ref.shape[0]})"
            )
        if c.shape[2] != ref.shape[2]:
            raise ShapeMismatchError(
                f"{n}: {c.shape[2]} channel(s) but {names[0]} has {ref.shape[2]}"
            )
        if p[1] != parsed[0][1]:
            raise ShapeMismatchError(f"{n}: {p[1]}-bit but {names[0]} is {parsed[0][1]}-bit")
    if ref.shape[2] == 1:
        codes = [np.repeat(c, 3, axis=2) for c in codes]
    codes = [np.ascontiguousarray(c) for c in codes]
    note = ""
    if times is None:
        times, note = exif_exposures(names, *zip(*(p[2] for p in parsed)))
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    if t.size != len(codes):
        raise InputError(f"got {t.size} exposure times for {len(codes)} images")
    t = check_times(t, names)
    if check_order:
        check_brightness_order(codes, t, names)
    raws = [p[4] for p in parsed]
    if any(r is not None for r in raws) and any(r is None for r in raws):
        first, other = raws.index(next(r for r in raws if r is not None)), raws.index(None)
        raise InputError(f"{names[first]} is a camera RAW exposure but {names[other]} is not; "
                         "merge RAW files with RAW files")
    raw = raws[len(raws) // 2]  # the middle exposure's white balance and colour matrix
    return ExposureStack(codes=codes, times=t, bit_depth=parsed[0][1], names=names, note=note, raw=raw)
