"""OpenEXR reading and writing through the ``OpenEXR`` package (3.x API).

Channels are read separately and promoted to float32 (half and uint channels alike); RGB, RGBA
and luminance-only (``Y``) files are accepted.  The ``envmap`` attribute (lat-long or cube) is
reported so that probe code can detect the layout.  Writing is float32 by default, half on
request (with a warning when values exceed the float16 maximum of 65504).
"""

from __future__ import annotations

import io
import os
import sys
import tempfile
import warnings

import numpy as np

from relightviewer.errors import FormatError, InputError

__all__ = ["read_exr", "write_exr", "write_exr_bands", "HALF_MAX"]

HALF_MAX = 65504.0


def _find_channels(names: list[str]) -> tuple[list[str], str | None]:
    """Pick the R, G, B (and A) channel names, allowing a layer prefix such as ``diffuse.R``."""
    by_suffix: dict[str, str] = {}
    for n in sorted(names, key=lambda s: s.count(".")):  # prefer un-layered names
        suffix = n.rsplit(".", 1)[-1].upper()
        by_suffix.setdefault(suffix, n)
    if all(k in by_suffix for k in ("R", "G", "B")):
        return [by_suffix["R"], by_suffix["G"], by_suffix["B"]], by_suffix.get("A")
    if "Y" in by_suffix:
        return [by_suffix["Y"]] * 3, by_suffix.get("A")
    raise FormatError(f"no R, G, B or Y channels (found {', '.join(sorted(names))})")


def _flush_c_streams() -> None:
    """``fflush(NULL)``: push what C code has buffered for stdout/stderr to the descriptors now."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to call: nothing buffered by it either
        pass


class _LibraryOutput:
    """Hold what the OpenEXR library prints on file descriptors 1 and 2 while it reads a file.

    On a corrupt file the bindings print their own line on stdout ("Warning: Exception raised
    reading pixel data ...") and the C++ library may print on stderr, and a read may still return
    (zero-filled) pixels; the user should see one error line.  ``complaint`` is the first such
    line about the file (the read then failed, whatever it returned); everything else held is
    printed again afterwards on its own descriptor, so nothing else is lost.
    """

    def __init__(self, path):
        self.path = str(path)
        self.complaint = ""
        self._held = []

    def __enter__(self):
        _flush_c_streams()
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (AttributeError, OSError, ValueError):
                pass
        for fd in (1, 2):
            try:
                saved = os.dup(fd)
            except OSError:  # no such descriptor
                continue
            held = tempfile.TemporaryFile()
            os.dup2(held.fileno(), fd)
            self._held.append((fd, saved, held))
        # the bindings' warning is a Python print(): it goes to sys.stdout, whatever that is now
        self._streams = (sys.stdout, sys.stderr)
        sys.stdout, sys.stderr = io.StringIO(), io.StringIO()
        return self

    def _ours(self, line: str) -> bool:
        return self.path in line or line.startswith("Warning: Exception raised")

    def __exit__(self, *exc):
        _flush_c_streams()  # C++ code writes through C stdio, buffered when not a terminal
        py_out, py_err = sys.stdout.getvalue(), sys.stderr.getvalue()
        sys.stdout, sys.stderr = self._streams
        for text, stream in ((py_out, sys.stdout), (py_err, sys.stderr)):
            lines = text.splitlines(keepends=True)
            ours = [ln for ln in lines if self._ours(ln)]
            if ours and not self.complaint:
                self.complaint = ours[0].strip()
            rest = "".join(ln for ln in lines if not self._ours(ln))
            if rest and stream is not None:
                stream.write(rest)
        for fd, saved, held in self._held:
            os.dup2(saved, fd)
            os.close(saved)
            held.seek(0)
            lines = held.read().decode(errors="replace").splitlines(keepends=True)
            held.close()
            ours = [ln for ln in lines if self._ours(ln)]
            if ours and not self.complaint:
                self.complaint = ours[0].strip()
            rest = "".join(ln for ln in lines if not self._ours(ln))
            if rest:
                os.write(fd, rest.encode())
        return False


def read_exr(path, with_alpha: bool = False) -> tuple[np.ndarray, dict]:
    """Read an OpenEXR file.

    Returns ``(image, info)`` with ``image`` ``(H, W, 3) float32`` (``(H, W, 4)`` with
    ``with_alpha`` when the file has alpha; otherwise alpha 1) and ``info`` holding ``envmap``
    (``"latlong"``, ``"cube"`` or ``None``), ``channels`` (name → dtype) and ``has_alpha``.
    """
    import OpenEXR

    from relightviewer.imageio.atomic import check_input_file
    from relightviewer.imageio.budget import check_image_size

    path = check_input_file(path, "an image file")
    try:
        with _LibraryOutput(path) as lib:
            head = OpenEXR.File(str(path), header_only=True).header()
        if lib.complaint:
            raise RuntimeError(lib.complaint)
        (x0, y0), (x1, y1) = (np.asarray(v, dtype=np.int64) for v in head["dataWindow"])
        nch = len(head.get("channels", ())) or 1
    except Exception as exc:  # OpenEXR raises plain RuntimeError/Exception for corrupt files
        raise FormatError(f"{path}: not a readable OpenEXR file ({exc})") from exc
    if "tiles" not in head and head.get("type") not in (None, OpenEXR.scanlineimage, OpenEXR.tiledimage):
        raise FormatError(f"{path}: deep or multi-part OpenEXR data is not supported")
    # Every channel as stored (up to 4 bytes) plus the float32 RGB result.
    w, h = int(x1 - x0 + 1), int(y1 - y0 + 1)
    banded = (not with_alpha and w * h * 12 > _BANDED_ABOVE and "tiles" not in head
              and head.get("type") in (None, OpenEXR.scanlineimage))  # fmt: skip
    # Every channel as stored (up to 4 bytes) plus the float32 RGB result; read band by band,
    # the float32 result and one band of rows.
    check_image_size(w, h, str(path), file_size=path.stat().st_size, bytes_per_pixel=12 if banded else 12 + 4 * nch)
    if banded:
        got = _read_exr_bands(path, head)
        if got is not None:
            return got
        check_image_size(w, h, str(path), file_size=path.stat().st_size, bytes_per_pixel=12 + 4 * nch)
    try:
        with _LibraryOutput(path) as lib:
            f = OpenEXR.File(str(path), separate_channels=True)
            header = f.header()
            channels = f.channels()
        if lib.complaint:
            raise RuntimeError(lib.complaint)
    except Exception as exc:  # OpenEXR raises plain RuntimeError/Exception for corrupt files
        raise FormatError(f"{path}: not a readable OpenEXR file ({exc})") from exc
    try:
        rgb_names, alpha_name = _find_channels(list(channels))
    except FormatError as exc:
        raise FormatError(f"{path}: {exc}") from None
    planes = [np.asarray(channels[n].pixels, dtype=np.float32) for n in rgb_names]
    if any(p.shape != planes[0].shape for p in planes):
        raise FormatError(f"{path}: channels have different sizes (subsampled channels are not supported)")
    image = np.stack(planes, axis=-1)
    if with_alpha:
        alpha = (
            np.asarray(channels[alpha_name].pixels, dtype=np.float32)
            if alpha_name
            else np.ones(image.shape[:2], np.float32)
        )
        image = np.concatenate([image, alpha[..., None]], axis=-1)
    env = header.get("envmap")
    envmap = None
    if env is not None:
        envmap = "cube" if env == OpenEXR.Envmap.ENVMAP_CUBE else "latlong"
    info = {
        "envmap": envmap,
        "channels": {n: str(np.asarray(c.pixels).dtype) for n, c in channels.items()},
        "has_alpha": alpha_name is not None,
    }
    return np.ascontiguousarray(image), info


def write_exr(path, image: np.ndarray, half: bool = False, envmap: str | None = None) -> None:
    """Write ``(H, W, 3|4)`` float data as a ZIP-compressed scanline OpenEXR file, atomically.

    ``half=True`` stores float16 (values beyond ±65504 are clamped to it, with a warning);
    NaN or infinite values are refused (:class:`~relightviewer.errors.OutputError`);
    ``envmap`` may be ``"latlong"`` or ``"cube"`` to tag an environment map.
    """
    import OpenEXR

    from relightviewer.imageio.atomic import atomic_write_with, finite_for_writing

    image = np.asarray(image)
    if image.ndim == 2:
        image = image[..., None].repeat(3, axis=-1)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise InputError(f"EXR needs an (H, W, 3) or (H, W, 4) image, got shape {image.shape}")
    if image.shape[2] == 3 and image.nbytes > _BANDED_ABOVE:
        # a large image goes out in bands (the same pixels): no full-size float16/float32 channel
        # copies or finite mask next to it
        h, w = image.shape[:2]
        step = max(1, _BAND_BYTES // (12 * w))
        write_exr_bands(path, h, w, (image[y : y + step] for y in range(0, h, step)), half=half, envmap=envmap)
        return
    dtype = np.float16 if half else np.float32
    image = finite_for_writing(path, image)
    if half:
        peak = float(np.max(np.abs(image))) if image.size else 0.0
        if peak > HALF_MAX:
            warnings.warn(
                f"{path}: values up to {peak:g} exceed the float16 maximum {HALF_MAX:g} and are clamped to it; "
                "write float32 (without --half) to keep them",
                stacklevel=2,
            )
            image = np.clip(image, -HALF_MAX, HALF_MAX)
    names = "RGBA"[: image.shape[2]]
    with np.errstate(over="ignore"):
        channels = {n: np.ascontiguousarray(image[..., i].astype(dtype)) for i, n in enumerate(names)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    if envmap is not None:
        if envmap not in ("latlong", "cube"):
            raise InputError(f"envmap must be 'latlong' or 'cube', not {envmap!r}")
        header["envmap"] = OpenEXR.Envmap.ENVMAP_CUBE if envmap == "cube" else OpenEXR.Envmap.ENVMAP_LATLONG

    def _write(tmp: str) -> None:
        OpenEXR.File(header, channels).write(tmp)

    atomic_write_with(path, _write)


#: Bytes of float32 RGB rows :func:`read_exr` converts at once for a large scanline file.
_BAND_BYTES = 16 << 20
#: Decoded float32 RGB size above which :func:`read_exr` reads a scanline file band by band.
_BANDED_ABOVE = 256 << 20
_DTYPES = {"HALF": "float16", "FLOAT": "float32", "UINT": "uint32"}


def _read_exr_bands(path, head: dict) -> tuple[np.ndarray, dict] | None:
    """Read a large single-part scanline file's R, G, B channels into one float32 image, band by
    band through the library's scanline-range reads (the bindings' ``InputFile``): memory is the
    result and one band, not the result plus every channel as stored plus their float32 copies.
    None when the file is not one for this path (tiled, subsampled channels, no RGB/Y)."""
    import Imath
    import OpenEXR

    (x0, y0), (x1, y1) = (np.asarray(v, dtype=np.int64) for v in head["dataWindow"])
    w, h = int(x1 - x0 + 1), int(y1 - y0 + 1)
    try:
        with _LibraryOutput(path) as lib:
            f = OpenEXR.InputFile(str(path))
        if lib.complaint:
            raise RuntimeError(lib.complaint)
    except Exception as exc:  # the bindings raise plain exceptions for corrupt data
        raise FormatError(f"{path}: not a readable OpenEXR file ({exc})") from exc
    try:
        chans = f.header().get("channels") or {}
        try:
            rgb_names, alpha_name = _find_channels(list(chans))
        except FormatError:
            return None
        if any(chans[n].xSampling != 1 or chans[n].ySampling != 1 for n in rgb_names):
            return None
        image = np.empty((h, w, 3), dtype=np.float32)
        step = max(1, _BAND_BYTES // (12 * w))
        as_float = Imath.PixelType(Imath.PixelType.FLOAT)
        try:
            with _LibraryOutput(path) as lib:
                for r in range(0, h, step):
                    k = min(step, h - r)
                    for c, name in enumerate(rgb_names):
                        raw = f.channel(name, as_float, int(y0) + r, int(y0) + r + k - 1)
                        image[r : r + k, :, c] = np.frombuffer(raw, dtype=np.float32).reshape(k, w)
                        del raw
            if lib.complaint:
                raise RuntimeError(lib.complaint)
        except Exception as exc:
            raise FormatError(f"{path}: not a readable OpenEXR file ({exc})") from exc
        env = head.get("envmap")
        info = {
            "envmap": None if env is None else "cube" if env == OpenEXR.Envmap.ENVMAP_CUBE else "latlong",
            "channels": {n: _DTYPES.get(str(c.type), str(c.type)) for n, c in chans.items()},
            "has_alpha": alpha_name is not None,
        }
        return image, info
    finally:
        f.close()


def write_exr_bands(path, height: int, width: int, bands, half: bool = False, envmap: str | None = None) -> None:
    """Write a ZIP-compressed scanline OpenEXR file from ``bands`` (``(k, width, 3)`` float rows
    from the top adding up to ``height``), atomically; memory is one band.

    The same file :func:`write_exr` writes (float32, or float16 with ``half``: values beyond
    ±65504 clamped with one warning at the end); ``envmap`` tags a lat-long or cube map.  The
    bindings' scanline writer (``OutputFile``) knows no ``envmap`` attribute: a one-byte string
    attribute of the same name is written and its 19 header bytes are then rewritten in place as
    the ``envmap`` attribute (same length, so no offset moves).
    """
    import Imath
    import OpenEXR

    from relightviewer.imageio.atomic import atomic_write_with, finite_for_writing

    height, width = int(height), int(width)
    if envmap is not None and envmap not in ("latlong", "cube"):
        raise InputError(f"envmap must be 'latlong' or 'cube', not {envmap!r}")
    dtype = np.float16 if half else np.float32
    kind = Imath.PixelType(Imath.PixelType.HALF if half else Imath.PixelType.FLOAT)
    header = OpenEXR.Header(width, height)
    header["compression"] = Imath.Compression(Imath.Compression.ZIP_COMPRESSION)
    header["channels"] = {n: Imath.Channel(kind) for n in "RGB"}
    if envmap is not None:
        header["envmap"] = b"X"
    peak = [0.0]

    def _write(tmp: str) -> None:
        out = OpenEXR.OutputFile(tmp, header)
        done = 0
        try:
            for band in bands:
                band = finite_for_writing(path, np.asarray(band))
                if band.ndim != 3 or band.shape[1:] != (width, 3) or done + band.shape[0] > height:
                    raise InputError(f"{path}: a band of shape {band.shape} does not fit a {width}x{height} image "
                                     f"after {done} rows")
                if half:
                    peak[0] = max(peak[0], float(np.max(np.abs(band))) if band.size else 0.0)
                with np.errstate(over="ignore"):
                    planes = {n: np.ascontiguousarray(np.clip(band[..., i], -HALF_MAX, HALF_MAX) if half
                                                      else band[..., i]).astype(dtype).tobytes()
                              for i, n in enumerate("RGB")}  # fmt: skip
                out.writePixels(planes, band.shape[0])
                done += band.shape[0]
        finally:
            out.close()
        if done != height:
            raise InputError(f"{path}: {done} of {height} rows were given")
        if envmap is not None:
            _tag_envmap(tmp, envmap)

    atomic_write_with(path, _write)
    if peak[0] > HALF_MAX:
        warnings.warn(f"{path}: values up to {peak[0]:g} exceed the float16 maximum {HALF_MAX:g} and are clamped to "
                      "it; write float32 (without --half) to keep them", stacklevel=2)


def _tag_envmap(path: str, envmap: str) -> None:
    """Turn the placeholder ``envmap`` string attribute of :func:`write_exr_bands` into OpenEXR's
    ``envmap`` attribute (``0`` lat-long, ``1`` cube), in place."""
    placeholder = b"envmap\x00string\x00\x01\x00\x00\x00X"
    with open(path, "r+b") as f:
        head = f.read(1 << 16)
        at = head.find(placeholder)
        if at < 0:
            raise OSError(f"the envmap placeholder was not found in the header of {path}")
        f.seek(at)
        f.write(b"envmap\x00envmap\x00\x01\x00\x00\x00" + (b"\x00" if envmap == "latlong" else b"\x01"))
