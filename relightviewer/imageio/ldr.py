"""8- and 16-bit LDR images (PNG, TIFF, JPEG, ...) through Pillow, with EXIF exposure data.

Pixel codes are scaled to [0, 1] float32 *without* linearisation: the camera response is
unknown until :mod:`relightviewer.hdr` recovers it, which is why :func:`read_ldr` also returns
the raw integer codes.  Pillow truncates 16-bit colour PNG/TIFF to 8 bit, so those (and only
those) are decoded with OpenCV, imported lazily.

:func:`prefetch_ldr` decodes files in background threads (Pillow releases the GIL while it
decodes) that :func:`read_ldr` then takes instead of decoding them itself: ``hdr merge`` starts
it before it imports numpy and the HDR code.  This module imports numpy only when it makes
arrays, so that the prefetch can start first.
"""

from __future__ import annotations

import math
import os
import stat
import threading
import warnings
from collections import deque
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from pathlib import Path
from struct import error as struct_error
from typing import TYPE_CHECKING

from relightviewer.cores import idle_cores as _idle_cores
from relightviewer.errors import FormatError, InputError

if TYPE_CHECKING:
    import numpy as np

__all__ = ["LdrImage", "read_ldr", "write_ldr", "prefetch_ldr", "LdrPrefetch", "LDR_SUFFIXES", "RAW_SUFFIXES"]

LDR_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp", ".ppm", ".pgm")
#: Camera RAW files: many are TIFF containers whose first page is a small 8-bit preview, which
#: Pillow would read silently; they are refused here and read by :mod:`relightviewer.hdr.raw`.
RAW_SUFFIXES = (".dng", ".nef", ".nrw", ".cr2", ".cr3", ".crw", ".arw", ".srf", ".sr2", ".orf", ".rw2", ".raf",
                ".pef", ".srw", ".rwl", ".raw", ".3fr", ".fff", ".iiq", ".erf", ".kdc", ".dcr", ".mrw", ".mef",
                ".mos", ".x3f")

_EXIF_IFD = 0x8769
_TAG_EXPOSURE_TIME = 33434
_TAG_F_NUMBER = 33437
_TAG_ISO = 34855
_TAG_SHUTTER_SPEED = 37377


@dataclass
class LdrImage:
    """An LDR image as the HDR merge needs it.

    image : (H, W, 3) float32, codes / (2**bit_depth - 1), not linearised (made on first use:
        the HDR merge reads only the codes)
    codes : (H, W, 3) uint8 or uint16, the integer codes as stored
    bit_depth : 8 or 16
    exposure_time : seconds from EXIF (ExposureTime, else 2**-ShutterSpeedValue), or None
    f_number, iso : from EXIF when present
    """

    codes: np.ndarray
    bit_depth: int
    exposure_time: float | None = None
    f_number: float | None = None
    iso: float | None = None
    extra: dict = field(default_factory=dict)

    @cached_property
    def image(self) -> np.ndarray:
        import numpy as np

        return self.codes.astype(np.float32) * np.float32(1.0 / (2**self.bit_depth - 1))


def _rational(value) -> float | None:
    try:
        if isinstance(value, tuple) and len(value) == 2:
            return float(Fraction(int(value[0]), int(value[1])))
        v = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return v if math.isfinite(v) else None


def _exif(im) -> dict:
    out: dict = {}
    try:
        exif = im.getexif()
        ifd = dict(exif.get_ifd(_EXIF_IFD))
    except Exception:  # malformed EXIF must not stop the pixels from loading
        return out
    tags = {**dict(exif), **ifd}
    t = _rational(tags.get(_TAG_EXPOSURE_TIME))
    if t is None or t <= 0:
        s = _rational(tags.get(_TAG_SHUTTER_SPEED))
        t = 2.0 ** (-s) if s is not None else None
    out["exposure_time"] = t if t is not None and t > 0 else None
    out["f_number"] = _rational(tags.get(_TAG_F_NUMBER))
    iso = tags.get(_TAG_ISO)
    if isinstance(iso, tuple):
        iso = iso[0] if iso else None
    out["iso"] = _rational(iso)
    return out


def _bit_depth_16(path: Path, im) -> bool:
    if im.format == "PNG":
        with open(path, "rb") as f:
            head = f.read(25)
        return len(head) == 25 and head[24] == 16
    if im.format == "TIFF":
        bps = im.tag_v2.get(258)
        if isinstance(bps, tuple):
            bps = bps[0]
        return bps == 16
    return False


def _open_checked(path: Path):
    """``Image.open(path)`` once its declared size passed the memory budget (the caller ignores
    DecompressionBombWarning: the budget decides)."""
    from PIL import Image

    from relightviewer.imageio.budget import check_image_size

    im = Image.open(path)
    w, h = im.size
    lossy = im.format in ("JPEG", "WEBP", "MPO")
    try:  # the float32 RGB result (the budget counts decoded images as float32 RGB)
        check_image_size(w, h, str(path), file_size=path.stat().st_size, bytes_per_pixel=12, lossy=lossy)
    except BaseException:
        im.close()
        raise
    return im


def read_ldr(path) -> LdrImage:
    """Read an 8- or 16-bit image file; see :class:`LdrImage`."""
    import numpy as np
    from PIL import Image, UnidentifiedImageError

    from relightviewer.imageio.atomic import check_input_file

    path = check_input_file(path, "an image file")
    if path.suffix.lower() in RAW_SUFFIXES:
        raise FormatError(f"{path}: a camera RAW file; only `hdr merge`/`hdr response` read RAW (through rawpy)")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    im = _take_prefetched(path)  # opened and checked as below, often decoded already
    try:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # our own budget decides
                if im is None:
                    im = _open_checked(path)
                im.load()
        except BaseException:
            if im is not None:
                im.close()
            raise
    except Image.DecompressionBombError as exc:
        raise InputError(f"{path}: declares too many pixels to decode ({exc})") from exc
    except MemoryError:
        raise InputError(f"{path}: not enough memory to decode this image") from None
    except UnidentifiedImageError as exc:
        if path.suffix.lower() in (".hdr", ".pic", ".exr"):
            raise FormatError(
                f"{path}: not an 8- or 16-bit photo (PNG, JPEG, TIFF, ...); HDR files cannot be used here"
            ) from exc
        raise FormatError(f"{path}: not an image file Pillow can read (PNG, JPEG, TIFF, BMP, WebP, PNM)") from exc
    except (OSError, SyntaxError, ValueError, EOFError, struct_error, IndexError, TypeError) as exc:
        raise FormatError(f"{path}: corrupt or truncated image ({exc})") from exc
    if im.format == "TIFF" and 50706 in im.tag_v2:  # DNGVersion: a DNG named .tif; page 1 may be a preview
        raise FormatError(f"{path}: a DNG camera RAW file; rename it .dng for `hdr merge` (read through rawpy)")
    meta = _exif(im)
    sixteen = _bit_depth_16(path, im)
    if sixteen and im.mode in ("RGB", "RGBA", "RGBX"):
        import cv2

        arr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if arr is None or arr.dtype != np.uint16:
            raise FormatError(f"{path}: cannot decode this 16-bit colour image")
        codes = arr[..., 2::-1] if arr.ndim == 3 else np.repeat(arr[..., None], 3, axis=-1)
        depth = 16
    elif im.mode in ("I;16", "I;16B", "I;16L", "I;16N") or (sixteen and im.mode == "I"):
        g = np.asarray(im).astype(np.uint16)
        codes = np.repeat(g[..., None], 3, axis=-1)
        depth = 16
    elif im.mode in ("F", "I"):
        raise FormatError(f"{path}: {im.mode}-mode (32-bit) images are not LDR; save them as EXR")
    else:
        if im.mode != "RGB":
            im = im.convert("RGB")
        codes = np.asarray(im, dtype=np.uint8)
        depth = 8
    codes = np.ascontiguousarray(codes)
    return LdrImage(
        codes=codes,
        bit_depth=depth,
        exposure_time=meta.get("exposure_time"),
        f_number=meta.get("f_number"),
        iso=meta.get("iso"),
    )


#: Decoded pixels (bytes; Pillow holds RGB in 4 bytes a pixel) a prefetch keeps ahead of the
#: reader at most: a bracket of 24-megapixel photos is decoded three images ahead.
PREFETCH_BYTES = 256 << 20
#: Files a prefetch opens ahead at most (each stays open until it is decoded).
PREFETCH_FILES = 64


def _prefetch_key(path) -> str:
    return os.path.abspath(os.fspath(path))


class _Item:
    __slots__ = ("im", "nbytes", "state", "caught")

    def __init__(self, im, caught):
        self.im, self.nbytes, self.state, self.caught = im, 4 * im.size[0] * im.size[1], "pending", caught


class LdrPrefetch:
    """Files opened by :func:`prefetch_ldr`, decoded by background threads while it is entered
    (a context manager); :func:`read_ldr` takes them.

    An image a thread has not started on is decoded by the :func:`read_ldr` that asks for it, and
    one that failed to decode is read again from its file, so that every error is the one
    :func:`read_ldr` gives.  Closing stops the threads after their current image.
    """

    def __init__(self, items: dict, workers: int):
        self._items = items
        self._queue = deque(items)
        self._held = 0  # bytes decoded and not yet taken
        self._closed = False
        self._cond = threading.Condition()
        self._threads = [threading.Thread(target=self._work, name="ldr-prefetch", daemon=True)
                         for _ in range(workers if items else 0)]

    def __enter__(self) -> LdrPrefetch:
        _PREFETCHES.append(self)
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _work(self) -> None:
        while True:
            with self._cond:
                while not self._closed and self._queue and self._held >= PREFETCH_BYTES:
                    self._cond.wait()
                if self._closed or not self._queue:
                    return
                item = self._items[self._queue.popleft()]
                item.state = "running"
            try:
                item.im.load()  # Pillow's decoders release the GIL
                state = "done"
            except Exception:  # noqa: BLE001 - read_ldr reads the file again and says what is wrong
                state = "failed"
            with self._cond:
                item.state = state
                self._held += item.nbytes if state == "done" else 0
                self._cond.notify_all()

    def take(self, path):
        """The opened (maybe decoded) image of ``path``, or None: read it yourself."""
        key = _prefetch_key(path)
        with self._cond:
            item = self._items.pop(key, None)
            if item is None:
                return None
            if item.state == "pending":
                self._queue.remove(key)
            while item.state == "running":
                self._cond.wait()
            if item.state == "done":
                self._held -= item.nbytes
                self._cond.notify_all()
        if item.state == "failed":
            item.im.close()
            return None
        for w in item.caught:  # what Image.open warned, now in the reader's thread
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return item.im

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for t in self._threads:
            if t.is_alive():
                t.join()
        for item in self._items.values():
            item.im.close()
        self._items.clear()
        if self in _PREFETCHES:
            _PREFETCHES.remove(self)


_PREFETCHES: list[LdrPrefetch] = []


def _take_prefetched(path):
    for prefetch in list(_PREFETCHES):
        im = prefetch.take(path)
        if im is not None:
            return im
    return None


def _workers(n: int) -> int:
    """One thread per idle core (the reader's own thread decodes too), at most 4; 0: none is idle."""
    return max(0, min(n, _idle_cores(), 4))


def prefetch_ldr(paths, workers: int | None = None) -> LdrPrefetch:
    """Open the LDR image files among ``paths`` and decode them in background threads while the
    returned :class:`LdrPrefetch` is entered; :func:`read_ldr` of one of them takes its pixels.

    Only regular files that are not camera RAW are opened, each once its declared size passes the
    memory budget as :func:`read_ldr` checks it; 16-bit colour images (decoded through OpenCV),
    DNGs named .tif and anything Pillow cannot open are left to :func:`read_ldr`.  Nothing is
    raised here: a file that cannot be prefetched is simply read later.  Needs no numpy.

    ``workers``: decoding threads; default one per idle core (:func:`relightviewer.cores.idle_cores`, at most 4), and
    none, with nothing opened, when no core is idle.
    """
    paths = list(paths)
    workers = _workers(len(paths)) if workers is None else max(1, int(workers))
    if workers == 0:
        return LdrPrefetch({}, 0)
    from PIL import Image

    items: dict = {}
    for p in paths[:PREFETCH_FILES]:
        path, key = Path(p), _prefetch_key(p)
        if key in items or path.suffix.lower() in RAW_SUFFIXES:
            continue
        im = None
        try:
            if not stat.S_ISREG(os.stat(path).st_mode) or not os.access(path, os.R_OK):
                continue
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                im = _open_checked(path)
            if (_bit_depth_16(path, im) and im.mode in ("RGB", "RGBA", "RGBX")) or (
                    im.format == "TIFF" and 50706 in im.tag_v2):
                im.close()
                continue
        except Exception:  # noqa: BLE001 - read_ldr opens it again and gives its own error
            if im is not None:
                im.close()
            continue
        items[key] = _Item(im, caught)
    return LdrPrefetch(items, min(workers, len(items)))


def write_ldr(path, image: np.ndarray, bit_depth: int = 8) -> None:
    """Write an LDR file atomically.

    ``image`` is either integer codes (uint8 / uint16) or float data in [0, 1] (clipped and
    rounded to ``bit_depth`` bits; no tone mapping — tone-map HDR data first).
    """
    import numpy as np
    from PIL import Image

    from relightviewer.imageio.atomic import atomic_write_with, finite_for_writing

    image = np.asarray(image)
    if image.ndim == 2:
        image = image[..., None]
    if image.ndim != 3 or image.shape[2] not in (1, 3, 4):
        raise InputError(f"an LDR image must be (H, W), (H, W, 3) or (H, W, 4), got {image.shape}")
    if image.dtype.kind == "f":
        image = finite_for_writing(path, image)
        top = 2**bit_depth - 1
        codes = np.round(np.clip(image, 0.0, 1.0) * top).astype(np.uint16 if bit_depth == 16 else np.uint8)
    else:
        codes = image
    suffix = Path(path).suffix.lower()
    if codes.dtype == np.uint16 and codes.shape[2] > 1:
        import cv2

        bgr = codes[..., 2::-1] if codes.shape[2] == 3 else codes[..., [2, 1, 0, 3]]

        def _write16(tmp: str) -> None:
            if not cv2.imwrite(tmp, np.ascontiguousarray(bgr)):
                raise InputError(f"{path}: 16-bit colour output needs .png or .tif")

        atomic_write_with(path, _write16)
        return
    if codes.shape[2] == 1:
        pil = Image.fromarray(codes[..., 0])
    else:
        pil = Image.fromarray(np.ascontiguousarray(codes, dtype=np.uint8))  # no copy of uint8 codes
    if suffix in (".jpg", ".jpeg") and pil.mode == "RGBA":
        pil = pil.convert("RGB")
    atomic_write_with(path, lambda tmp: pil.save(tmp))
