"""Minimal DNG files with a known answer, for tests and benchmarks of the RAW reader.

There is no camera RAW file among the shipped data; :func:`write_dng` writes what a camera's DNG
holds at the least — an uncompressed RGGB colour-filter array of 16-bit samples with black and
white levels, a colour matrix, the as-shot neutral and an EXIF IFD with exposure time, f-number
and ISO — and LibRaw reads it like a camera's.  With the default colour matrix (XYZ -> linear
sRGB) camera RGB *is* linear sRGB, so a merged radiance can be compared with the radiance the
mosaic was made from (:func:`mosaic`).
"""

from __future__ import annotations

import struct
from fractions import Fraction
from pathlib import Path

import numpy as np

__all__ = ["XYZ_TO_SRGB", "mosaic", "write_dng"]

#: XYZ (D65) -> linear sRGB: as the DNG ColorMatrix1 it makes camera RGB equal linear sRGB.
XYZ_TO_SRGB = np.array([[3.2404542, -1.5371385, -0.4985314], [-0.9692660, 1.8760108, 0.0415560],
                        [0.0556434, -0.2040259, 1.0572252]])
_FMT = {1: "B", 2: "B", 3: "H", 4: "I", 5: "II", 10: "ii"}  # TIFF types: byte ascii short long (s)rational


def _rat(v):
    f = Fraction(float(v)).limit_denominator(1 << 20)
    return (f.numerator, f.denominator)


def _ifd(entries, offset: int) -> bytes:
    """One little-endian IFD placed at ``offset``, its long values right after it."""
    entries = sorted(entries)
    extra_at = offset + 2 + 12 * len(entries) + 4
    head, extra = struct.pack("<H", len(entries)), b""
    for tag, typ, vals in entries:
        raw = b"".join(struct.pack("<" + _FMT[typ], *(v if isinstance(v, tuple) else (v,))) for v in vals)
        if len(raw) <= 4:
            head += struct.pack("<HHI", tag, typ, len(vals)) + raw.ljust(4, b"\0")
        else:
            head += struct.pack("<HHII", tag, typ, len(vals), extra_at + len(extra))
            extra += raw + b"\0" * (len(raw) & 1)
    return head + struct.pack("<I", 0) + extra


def mosaic(exposed: np.ndarray, black: int = 512, white: int = 15000) -> np.ndarray:
    """Sensor samples of an ``(H, W, 3)`` exposure (1 = white): RGGB, clipped at the white level,
    ``(H, W) uint16``."""
    v = black + np.clip(exposed, 0.0, 1.0) * (white - black)
    cfa = v[..., 1].copy()
    cfa[0::2, 0::2] = v[0::2, 0::2, 0]
    cfa[1::2, 1::2] = v[1::2, 1::2, 2]
    return np.round(cfa).astype(np.uint16)


def write_dng(path, cfa: np.ndarray, exposure_time: float, f_number: float, iso: int, *,
              neutral=(1.0, 1.0, 1.0), black: int = 512, white: int = 15000,
              color_matrix=XYZ_TO_SRGB) -> Path:
    """Write an uncompressed DNG 1.4 of an RGGB mosaic ``cfa`` ``(H, W) uint16``; returns the path.

    ``neutral`` is the AsShotNeutral (the as-shot white balance multipliers are its inverse).
    """
    path = Path(path)
    h, w = cfa.shape
    data = np.ascontiguousarray(cfa, dtype="<u2").tobytes()
    exif_at = 8 + len(data)
    exif = _ifd([(33434, 5, [_rat(exposure_time)]), (33437, 5, [_rat(f_number)]), (34855, 3, [int(iso)])],
                exif_at)
    ifd0_at = exif_at + len(exif)

    def text(s):
        return list(s.encode() + b"\0")

    ifd0 = _ifd([
        (254, 4, [0]), (256, 4, [w]), (257, 4, [h]), (258, 3, [16]), (259, 3, [1]), (262, 3, [32803]),
        (271, 2, text("Relightviewer")), (272, 2, text("Test")), (273, 4, [8]), (274, 3, [1]), (277, 3, [1]),
        (278, 4, [h]), (279, 4, [len(data)]), (284, 3, [1]), (33421, 3, [2, 2]), (33422, 1, [0, 1, 1, 2]),
        (34665, 4, [exif_at]), (50706, 1, [1, 4, 0, 0]), (50707, 1, [1, 1, 0, 0]),
        (50708, 2, text("Relightviewer Test")), (50714, 4, [black]), (50717, 4, [white]),
        (50721, 10, [_rat(v) for v in np.asarray(color_matrix).ravel()]), (50728, 5, [_rat(v) for v in neutral]),
        (50778, 3, [21]),
    ], ifd0_at)  # fmt: skip
    path.write_bytes(b"II*\0" + struct.pack("<I", ifd0_at) + data + exif + ifd0)
    return path
