"""Image input and output for every format the project reads and writes.

Public API:

- :func:`read_image` (path) → ``(H, W, 3) float32``, linear for HDR formats, LDR codes scaled
  to [0, 1];
- :func:`read_image_info` → the same plus a metadata dict (EXR envmap, RGBE header, EXIF);
- :func:`write_image` (path, array) choosing the format by the suffix, atomically;
- :func:`read_ldr` → :class:`LdrImage` with the integer codes and EXIF exposure data.

Formats are detected by their magic bytes, not only the suffix.

The format modules (and numpy) are imported on first use of one of their names, so that
``relightviewer.imageio.atomic`` and :func:`relightviewer.imageio.ldr.prefetch_ldr` load without them.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING

from relightviewer.errors import FormatError, InputError

if TYPE_CHECKING:
    import numpy as np
from relightviewer.imageio.atomic import atomic_write_bytes, atomic_write_with, check_output_path, check_outputs

__all__ = [
    "read_image",
    "read_image_info",
    "write_image",
    "read_ldr",
    "write_ldr",
    "LdrImage",
    "read_rgbe",
    "write_rgbe",
    "read_exr",
    "write_exr",
    "read_pfm",
    "write_pfm",
    "check_outputs",
    "check_output_path",
    "check_image_outputs",
    "atomic_write_bytes",
    "atomic_write_with",
    "HDR_SUFFIXES",
    "LDR_SUFFIXES",
    "HALF_MAX",
    "sniff_format",
]

HDR_SUFFIXES = (".hdr", ".pic", ".rgbe", ".exr", ".pfm")

#: Names this package re-exports from its format modules, each loaded on first use.
_LAZY = {"HALF_MAX": "exr", "read_exr": "exr", "write_exr": "exr", "LDR_SUFFIXES": "ldr", "LdrImage": "ldr",
         "read_ldr": "ldr", "write_ldr": "ldr", "read_pfm": "pfm", "write_pfm": "pfm", "read_rgbe": "rgbe",
         "write_rgbe": "rgbe"}  # fmt: skip
_SUBMODULES = ("atomic", "budget", "exr", "ktx2", "ldr", "pfm", "rgbe")


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _lazy(name: str):
    """A re-exported name as the package holds it now (a test may have replaced it)."""
    return globals()[name] if name in globals() else __getattr__(name)


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY, *_SUBMODULES})

# First bytes of the LDR formats Pillow reads (PNG, JPEG, TIFF both byte orders, BMP, WebP, PNM).
_LDR_MAGIC = (b"\x89PNG", b"\xff\xd8\xff", b"II*\x00", b"MM\x00*", b"BM", b"RIFF", b"P1", b"P2", b"P3", b"P4",
              b"P5", b"P6")


def sniff_format(path) -> str:
    """``"rgbe"``, ``"exr"``, ``"pfm"`` or ``"ldr"`` from the file's first bytes."""
    from relightviewer.imageio.atomic import check_input_file

    path = check_input_file(path, "an image file")  # a FIFO or device is refused before it is opened
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from exc
    if not head:
        raise FormatError(f"{path}: empty file")
    if head[:4] == b"\x76\x2f\x31\x01":
        return "exr"
    if head.startswith(b"#?") or (b"\n#?RADIANCE" in head or b"\n#?RGBE" in head):
        return "rgbe"
    if head[:2] in (b"PF", b"Pf") and head[2:3].isspace():
        return "pfm"
    if any(head.startswith(m) for m in _LDR_MAGIC):
        return "ldr"
    # Unrecognised bytes: let the suffix pick the reader, whose error then names the right format.
    suffix = path.suffix.lower()
    if suffix in (".hdr", ".pic", ".rgbe"):
        return "rgbe"
    if suffix == ".exr":
        return "exr"
    if suffix == ".pfm":
        return "pfm"
    return "ldr"


def read_image_info(path) -> tuple[np.ndarray, dict]:
    """Read any supported image; returns ``((H, W, 3) float32, info)``.

    ``info["format"]`` is ``"rgbe"``, ``"exr"`` or ``"ldr"``; the rest depends on the format
    (``envmap`` for EXR, ``exposure``/``orientation`` for RGBE, ``ldr`` (:class:`LdrImage`) for
    LDR files).
    """
    import numpy as np

    fmt = sniff_format(path)
    if fmt == "rgbe":
        image, info = _lazy("read_rgbe")(path)
    elif fmt == "exr":
        image, info = _lazy("read_exr")(path)
    elif fmt == "pfm":
        image, info = _lazy("read_pfm")(path)
    else:
        ldr = _lazy("read_ldr")(path)
        image, info = ldr.image, {"ldr": ldr, "bit_depth": ldr.bit_depth}
    info["format"] = fmt
    flat = image.reshape(-1)  # in chunks: a full-size mask of a 16k probe would be 400 MB
    if not all(np.isfinite(flat[i : i + (1 << 22)]).all() for i in range(0, flat.size, 1 << 22)):
        raise FormatError(f"{path}: contains NaN or infinite pixels")
    return image, info


def read_image(path) -> np.ndarray:
    """Read any supported image as ``(H, W, 3) float32``."""
    return read_image_info(path)[0]


def _unknown_format(path: Path) -> InputError:
    suffix = path.suffix.lower()
    return InputError(f"{path}: unknown output format {suffix or '(no suffix)'}; use .hdr, .exr, .pfm, .png, .jpg "
                      "or .tif")


def check_image_outputs(paths) -> None:
    """Refuse, before any work, an image output whose suffix :func:`write_image` cannot write."""
    for path in paths:
        if path is not None and Path(path).suffix.lower() not in (*HDR_SUFFIXES, ".rgbe", *_lazy("LDR_SUFFIXES")):
            raise _unknown_format(Path(path))


def write_image(path, image: np.ndarray, **options) -> None:
    """Write ``image`` with the format chosen by ``path``'s suffix.

    ``.hdr``/``.pic`` → RLE Radiance RGBE; ``.exr`` → OpenEXR (``half=``, ``envmap=`` options);
    ``.pfm`` → little-endian Portable Float Map;
    ``.png``/``.jpg``/``.tif``... → LDR (``bit_depth=`` option; float data clipped to [0, 1]).
    """
    import numpy as np

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".hdr", ".pic", ".rgbe"):
        _lazy("write_rgbe")(path, np.asarray(image, dtype=np.float32)[..., :3], **options)
    elif suffix == ".exr":
        _lazy("write_exr")(path, image, **options)
    elif suffix == ".pfm":
        if options:
            raise InputError(f"{path}: PFM files take no write options ({', '.join(sorted(options))})")
        _lazy("write_pfm")(path, image)
    elif suffix in _lazy("LDR_SUFFIXES"):
        _lazy("write_ldr")(path, image, **options)
    else:
        raise _unknown_format(path)
