"""Camera RAW and DNG brackets through rawpy (LibRaw): linear data, so no response to recover.

Each exposure is demosaiced by LibRaw to 16-bit *linear camera RGB*: gamma (1, 1), no automatic
brightening, no maximum adjustment (``adjust_maximum_thr=0``: every exposure is scaled by the same
black and white levels, so codes stay proportional to exposure), white-balance multipliers 1 and
no colour matrix.  A channel that clipped on the sensor therefore reads 65535 exactly and is left
out of the merge channel by channel.  The merged camera-RGB radiance is then white-balanced (as
shot, daylight or none) and converted to linear sRGB with the camera matrix LibRaw uses, in
float32, so nothing clips after the merge.

Many RAW formats (.nef, .cr2, .arw, .dng, ...) are TIFF containers whose first page is a small
8-bit preview; :func:`relightviewer.imageio.read_ldr` refuses them, and the HDR commands route
every suffix of :data:`~relightviewer.imageio.ldr.RAW_SUFFIXES` here.

rawpy is imported lazily; without it the first RAW file gives one line naming ``pip install rawpy``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError, OptionError

__all__ = ["WHITE_BALANCES", "RawImage", "is_raw", "read_raw", "linear_response", "linear_weights",
           "camera_to_srgb"]

#: ``as-shot``: the camera's multipliers; ``daylight``: LibRaw's daylight multipliers; ``none``: 1, 1, 1.
WHITE_BALANCES = ("as-shot", "daylight", "none")

_TOP = 65535


@dataclass
class RawImage:
    """One demosaiced RAW exposure.

    codes : (H, W, 3) uint16, linear camera RGB (black 0, white level 65535, no white balance)
    exposure_time, f_number, iso : from the file's metadata (None when absent)
    wb_gains : (3,) float64, the chosen white balance, green = 1
    rgb_cam : (3, 3) float64, white-balanced camera RGB -> linear sRGB
    """

    codes: np.ndarray
    exposure_time: float | None
    f_number: float | None
    iso: float | None
    wb_gains: np.ndarray
    rgb_cam: np.ndarray
    bit_depth: int = 16


def is_raw(path) -> bool:
    """Whether ``path`` names a camera RAW file by its suffix (``.dng``, ``.nef``, ``.cr2``, ...)."""
    from relightviewer.imageio.ldr import RAW_SUFFIXES

    return Path(path).suffix.lower() in RAW_SUFFIXES


def _rawpy():
    try:
        import rawpy
    except ImportError:
        raise InputError("reading camera RAW files needs rawpy (LibRaw): pip install rawpy") from None
    return rawpy


def _positive(value) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if np.isfinite(v) and v > 0 else None


def _gains(multipliers) -> np.ndarray | None:
    m = np.asarray(multipliers, dtype=np.float64)[:3]
    if m.size < 3 or not np.all(np.isfinite(m)) or not np.all(m > 0):
        return None
    return m / m[1]


def read_raw(path, white_balance: str = "as-shot") -> RawImage:
    """Demosaic one RAW/DNG file to linear 16-bit camera RGB; see :class:`RawImage`.

    Raises :class:`FormatError` (one line) when LibRaw cannot read the file.
    """
    from relightviewer.imageio.atomic import check_input_file
    from relightviewer.imageio.budget import check_image_size

    if white_balance not in WHITE_BALANCES:
        raise OptionError(f"{{raw_wb}} {white_balance!r}: choose one of {', '.join(WHITE_BALANCES)}",
                          raw_wb="RAW white balance")
    path = check_input_file(path, "a RAW image file")
    rawpy = _rawpy()
    try:
        with rawpy.imread(str(path)) as raw:
            sizes = raw.sizes
            check_image_size(sizes.width, sizes.height, str(path), file_size=path.stat().st_size,
                             bytes_per_pixel=12)
            if raw.num_colors != 3:
                raise FormatError(f"{path}: a {raw.color_desc.decode(errors='replace')} sensor; only RGB "
                                  "(Bayer or X-Trans) RAW files are read")
            codes = raw.postprocess(
                output_bps=16, gamma=(1, 1), no_auto_bright=True, bright=1.0, adjust_maximum_thr=0.0,
                user_wb=[1.0, 1.0, 1.0, 1.0], output_color=rawpy.ColorSpace.raw,
                highlight_mode=rawpy.HighlightMode.Clip,
            )
            camera, daylight = _gains(raw.camera_whitebalance), _gains(raw.daylight_whitebalance)
            rgb_cam = np.asarray(raw.color_matrix, dtype=np.float64)[:3, :3]
            other = raw.other
    except rawpy.LibRawError as exc:
        what = type(exc).__name__.removeprefix("LibRaw").removesuffix("Error")
        raise FormatError(f"{path}: not a RAW file LibRaw can read ({what}: {exc})") from None
    except MemoryError:
        raise InputError(f"{path}: not enough memory to decode this RAW file") from None
    gains = {"as-shot": camera, "daylight": daylight, "none": np.ones(3)}[white_balance]
    if gains is None:
        warnings.warn(f"{path}: no {white_balance.replace('-', ' ')} white balance in the file; using none",
                      _hdr_warning(), stacklevel=2)
        gains = np.ones(3)
    if not np.all(np.isfinite(rgb_cam)) or abs(np.linalg.det(rgb_cam)) < 1e-6:
        warnings.warn(f"{path}: no usable camera colour matrix; the radiance is left in camera RGB",
                      _hdr_warning(), stacklevel=2)
        rgb_cam = np.eye(3)
    return RawImage(np.ascontiguousarray(codes), _positive(other.shutter_speed), _positive(other.aperture),
                    _positive(other.iso_speed), gains, rgb_cam)


def _hdr_warning():
    from relightviewer.hdr.times import HdrWarning

    return HdrWarning


def linear_response():
    """The response of linear 16-bit data: ``g(z) = ln(z / 65535)`` (code 0 held at ln(0.5/65535)).

    Returns a 16-bit :class:`~relightviewer.hdr.response.ResponseCurve` with 65536 codes.
    """
    from relightviewer.hdr.response import ResponseCurve

    z = np.arange(_TOP + 1, dtype=np.float64)
    g = np.log(np.maximum(z, 0.5) / _TOP)
    return ResponseCurve(z, g, bit_depth=16, method="linear (RAW)", info={"linear": True})


def linear_weights(shoulder: float = 0.9) -> np.ndarray:
    """Merge weights for linear codes, ``(65536, 3) float64``.

    The log-domain merge averages ``ln(z / t)``; with photon noise its variance falls as ``1/z``,
    so the weight rises with ``z``.  It rolls off smoothly from ``shoulder`` × white to 0 just
    below white (demosaicing blurs clipped edges into the codes below 65535) to a floor of 1e-6, so
    that a pixel near white in every exposure still merges from them; codes 0 and 65535 weigh 0.
    """
    z = np.arange(_TOP + 1, dtype=np.float64) / _TOP
    top = 0.995
    s = np.clip((z - shoulder) / (top - shoulder), 0.0, 1.0)
    w = np.maximum(z * (1.0 - s * s * (3.0 - 2.0 * s)), 1e-6)
    w[0] = w[_TOP] = 0.0
    return np.repeat(w[:, None], 3, axis=1)


def camera_to_srgb(radiance: np.ndarray, wb_gains, rgb_cam) -> tuple[np.ndarray, int]:
    """White-balance and convert merged camera-RGB radiance to linear sRGB, float32.

    Out-of-gamut colours (a negative channel after the matrix) are set to 0 in that channel and
    counted: returns ``(radiance (H, W, 3) float32, pixels changed)``.
    """
    m = np.asarray(rgb_cam, dtype=np.float64) * np.asarray(wb_gains, dtype=np.float64)[None, :]
    out = np.empty(radiance.shape, dtype=np.float32)
    flat, res = radiance.reshape(-1, 3), out.reshape(-1, 3)
    step = 1 << 18
    negative = 0
    for i in range(0, flat.shape[0], step):
        chunk = flat[i : i + step].astype(np.float64) @ m.T
        bad = chunk < 0
        if bad.any():
            negative += int(np.count_nonzero(bad.any(axis=1)))
            chunk[bad] = 0.0
        res[i : i + step] = chunk
    return out, negative
