"""Portable Float Map (``.pfm``): uncompressed float32 RGB or grey, as HDRShop, Netpbm, OpenCV and
the Middlebury data sets write it.

Format: an ASCII header ``PF`` (RGB) or ``Pf`` (grey), whitespace, ``width height``, whitespace,
the scale/byte-order number, then exactly one whitespace byte and ``width × height × channels``
float32 values.  A negative scale means little-endian, a positive one big-endian; the rows are
stored bottom to top.  The scale's magnitude is returned in ``info["scale"]`` and not applied
(the common reading: HDRShop and OpenCV write 1 and take the values as they are).  Grey maps are
read as three equal channels.  Writing: ``PF``, little-endian (scale −1), float32, atomically;
NaN/Inf refused (:func:`~relightviewer.imageio.atomic.finite_for_writing`).

References
----------
P. Debevec, HDRShop PFM description (https://www.pauldebevec.com/Research/HDR/PFM/);
Netpbm ``pfm`` manual page.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError

__all__ = ["read_pfm", "write_pfm", "write_pfm_bands", "decode_pfm_bytes", "encode_pfm_bytes", "PFM_SUFFIXES"]

PFM_SUFFIXES = (".pfm",)

_HEADER = re.compile(rb"\A(P[Ff])\s+(\d+)\s+(\d+)\s+([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s")


def decode_pfm_bytes(data: bytes, name: str = "PFM data") -> tuple[np.ndarray, dict]:
    """Decode a PFM file's bytes: ``((H, W, 3) float32, info)`` with the top row first.

    ``info``: ``channels`` (1 or 3 in the file), ``scale`` (the header's magnitude),
    ``byte_order`` (``"little"``/``"big"``).
    """
    from relightviewer.imageio.budget import check_image_size

    m = _HEADER.match(data[:256])
    if m is None:
        raise FormatError(f"{name}: not a PFM file (expected 'PF' or 'Pf', width, height and scale)")
    kind, width, height, scale_text = m.group(1), int(m.group(2)), int(m.group(3)), m.group(4)
    if width < 1 or height < 1:
        raise FormatError(f"{name}: PFM size {width}x{height} is empty")
    try:
        scale = float(scale_text)
    except ValueError:
        raise FormatError(f"{name}: PFM scale {scale_text!r} is not a number") from None
    if scale == 0.0 or not np.isfinite(scale):
        raise FormatError(f"{name}: PFM scale must be a non-zero number (its sign gives the byte order)")
    channels = 3 if kind == b"PF" else 1
    check_image_size(width, height, name, file_size=len(data), bytes_per_pixel=12 + 4 * channels)
    start = m.end()
    need = width * height * channels * 4
    if len(data) - start < need:
        raise FormatError(f"{name}: PFM data is truncated ({len(data) - start} of {need} bytes for "
                          f"{width}x{height}x{channels} float32)")
    dtype = np.dtype("<f4" if scale < 0 else ">f4")
    flat = np.frombuffer(data, dtype=dtype, count=width * height * channels, offset=start)
    img = flat.reshape(height, width, channels)[::-1].astype(np.float32)
    if channels == 1:
        img = np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(img), {"channels": channels, "scale": abs(scale),
                                       "byte_order": "little" if scale < 0 else "big"}


def read_pfm(path) -> tuple[np.ndarray, dict]:
    """Read a ``.pfm`` file: ``((H, W, 3) float32, info)`` (see :func:`decode_pfm_bytes`)."""
    from relightviewer.imageio.atomic import check_input_file

    path = check_input_file(path, "an image file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from exc
    return decode_pfm_bytes(data, str(path))


def encode_pfm_bytes(image: np.ndarray) -> bytes:
    """``(H, W, 3)`` (or ``(H, W)`` grey) float data as PFM bytes: little-endian, bottom row first."""
    a = np.asarray(image, dtype=np.float32)
    if a.ndim == 3 and a.shape[2] == 4:
        a = a[..., :3]
    if a.ndim == 2:
        kind, a = b"Pf", a[..., None]
    elif a.ndim == 3 and a.shape[2] == 3:
        kind = b"PF"
    elif a.ndim == 3 and a.shape[2] == 1:
        kind = b"Pf"
    else:
        raise InputError(f"a PFM image must be (H, W, 3) or (H, W), not {a.shape}")
    h, w = a.shape[:2]
    return _header(kind, h, w) + np.ascontiguousarray(a[::-1], dtype="<f4").tobytes()


def _header(kind: bytes, height: int, width: int) -> bytes:
    return kind + f"\n{width} {height}\n-1.0\n".encode("ascii")


def write_pfm(path, image: np.ndarray) -> None:
    """Write ``image`` as a little-endian PFM at ``path`` (atomically: temp file + rename)."""
    from relightviewer.imageio.atomic import atomic_write_bytes, finite_for_writing

    image = finite_for_writing(path, image)
    atomic_write_bytes(Path(path), encode_pfm_bytes(image))


def write_pfm_bands(path, height: int, width: int, bands) -> None:
    """Write an RGB PFM from ``bands`` (``(k, width, 3)`` float rows from the top adding up to
    ``height``), atomically: the bytes :func:`write_pfm` writes, each band stored at its rows'
    offset (PFM keeps the bottom row first).  Memory is one band; NaN/Inf stop the write."""
    from relightviewer.imageio.atomic import atomic_write_with, finite_for_writing

    height, width = int(height), int(width)
    header = _header(b"PF", height, width)
    row_bytes = 12 * width

    def _write(tmp: str) -> None:
        done = 0
        with open(tmp, "wb") as f:
            f.write(header)
            f.truncate(len(header) + height * row_bytes)
            for band in bands:
                band = finite_for_writing(path, np.asarray(band))
                if band.ndim != 3 or band.shape[1:] != (width, 3) or done + band.shape[0] > height:
                    raise InputError(f"{path}: a band of shape {band.shape} does not fit a {width}x{height} image "
                                     f"after {done} rows")
                k = band.shape[0]
                f.seek(len(header) + (height - done - k) * row_bytes)
                f.write(np.ascontiguousarray(band[::-1], dtype="<f4").tobytes())
                done += k
        if done != height:
            raise InputError(f"{path}: {done} of {height} rows were given")

    atomic_write_with(Path(path), _write)
