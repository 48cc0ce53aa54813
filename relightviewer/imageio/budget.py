"""The memory budget: an image is checked against it *before* its pixels are allocated.

A file declares its size in a few header bytes, so a 400 KB PNG can claim 16384×8192 pixels and a
74-byte one 100000².  The readers (:mod:`~relightviewer.imageio.rgbe`, :mod:`~.exr`, :mod:`~.ldr`)
and the options that size an output (``--size``) call :func:`check_image_size` /
:func:`check_output_size` first and refuse, with one line, what would not fit:

* **the budget**: the bytes the decoded image needs (float32 RGB plus the reader's own buffers)
  must stay within :func:`memory_budget`: 2 GiB by default, which fits a 16384×8192 float32 probe
  (1.5 GiB); the environment variable ``RELIGHTVIEWER_MEMORY_LIMIT`` (``8G``, ``512M``, a byte
  count) sets another;
* **decompression bombs**: without ``RELIGHTVIEWER_MEMORY_LIMIT``, an image over
  :data:`BOMB_FLOOR` bytes decoded must not expand more than :data:`BOMB_RATIO` times its file
  (lossless formats: natural images expand 3–6×; JPEG and WebP: :data:`BOMB_RATIO_LOSSY`).
  Setting the variable accepts any image within it.
"""

from __future__ import annotations

import os
import re

from relightviewer.errors import FormatError, InputError, OptionError

__all__ = [
    "ENV_VAR",
    "DEFAULT_BUDGET",
    "BOMB_FLOOR",
    "BOMB_RATIO",
    "BOMB_RATIO_LOSSY",
    "memory_budget",
    "check_image_size",
    "check_output_size",
    "format_bytes",
]

ENV_VAR = "RELIGHTVIEWER_MEMORY_LIMIT"
#: Default budget in bytes (fits a 16384×8192 float32 RGB probe, 1.5 GiB).
DEFAULT_BUDGET = 2 << 30
#: Decoded size (bytes) below which the expansion ratio is not checked.
BOMB_FLOOR = 128 << 20
#: Largest decoded-float32 / file-size ratio for lossless formats (RGBE, EXR, PNG, TIFF...).
BOMB_RATIO = 16
#: ... and for lossy ones (JPEG, WebP), whose photos expand 20–60×.
BOMB_RATIO_LOSSY = 100

_UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}


def _explicit_budget() -> int | None:
    text = os.environ.get(ENV_VAR, "").strip()
    if not text:
        return None
    m = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([KMGT]?)(?:i?B)?", text.upper())
    if not m or float(m.group(1)) <= 0:
        raise InputError(f"{ENV_VAR}={text!r}: give a size such as 8G, 512M or a number of bytes")
    return int(float(m.group(1)) * _UNITS[m.group(2)])


def memory_budget() -> int:
    """Bytes one image (decoded or made) may take: ``RELIGHTVIEWER_MEMORY_LIMIT`` or 2 GiB."""
    explicit = _explicit_budget()
    return DEFAULT_BUDGET if explicit is None else explicit


def format_bytes(n: float) -> str:
    """``1.5 GiB``, ``384 MiB`` ..."""
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} bytes"


def check_image_size(width: int, height: int, name: str, *, file_size: int | None = None,
                     bytes_per_pixel: int = 12, lossy: bool = False) -> int:
    """Refuse an image whose declared ``width`` × ``height`` does not fit the budget.

    Parameters
    ----------
    width, height : int
        As declared by the file's header.
    name : str
        The file, for the message.
    file_size : int, optional
        Size of the file in bytes (enables the decompression-bomb check).
    bytes_per_pixel : int
        What decoding needs per pixel (12 = float32 RGB; readers add their own buffers).
    lossy : bool
        JPEG / WebP: the larger :data:`BOMB_RATIO_LOSSY` applies.

    Returns
    -------
    int
        The bytes needed.

    Raises
    ------
    FormatError
        A non-positive size.
    InputError
        Over the budget, or a decompression bomb.
    """
    if width <= 0 or height <= 0:
        raise FormatError(f"{name}: declares an empty image ({width}x{height})")
    need = int(width) * int(height) * int(bytes_per_pixel)
    explicit = _explicit_budget()
    budget = DEFAULT_BUDGET if explicit is None else explicit
    if need > budget:
        raise InputError(f"{name}: a {width}x{height} image needs {format_bytes(need)}, over the memory budget of "
                         f"{format_bytes(budget)}; set {ENV_VAR} (e.g. 16G) to allow more")
    ratio = BOMB_RATIO_LOSSY if lossy else BOMB_RATIO
    if explicit is None and file_size is not None and need > BOMB_FLOOR and need > ratio * max(file_size, 1):
        raise InputError(f"{name}: declares {width}x{height} pixels ({format_bytes(need)} decoded) in a file of "
                         f"{format_bytes(file_size)} (a decompression bomb?); set {ENV_VAR} (e.g. 4G) to read it")
    return need


def check_output_size(pixels: int, option: str, label: str, *, bytes_per_pixel: int = 12, value=None) -> int:
    """Refuse an option (``--size``) that makes an output of ``pixels`` pixels over the budget.

    Raises :class:`~relightviewer.errors.OptionError` naming ``option`` (and its ``value``, when
    given: ``--size 100000: the output would need ...``).
    """
    need = int(pixels) * int(bytes_per_pixel)
    budget = memory_budget()
    if need > budget:
        shown = "" if value is None else f" {value}"
        raise OptionError(f"{{{option}}}{shown}: the output would need {format_bytes(need)}, over the memory budget "
                          f"of {format_bytes(budget)}; use a smaller size or set {ENV_VAR}", **{option: label})
    return need
