"""Radiance RGBE (``.hdr`` / ``.pic``) reading and writing.

Format (Ward, "Real Pixels", Graphics Gems II, 1991; Radiance ``color.c``): a text header
(``#?RADIANCE`` magic, ``KEY=value`` lines, comments), a blank line, a resolution line such as
``-Y 512 +X 1024``, then scanlines of 4-byte RGBE pixels, either flat or new-style run-length
encoded (each scanline starts ``2 2 hi lo`` and stores the four byte planes one after the other
as packets: a count byte > 128 repeats the next byte ``count - 128`` times, otherwise ``count``
literal bytes follow).

Decoding uses Radiance's convention ``value = (mantissa + 0.5) * 2**(exponent - 136)`` and
``exponent == 0`` for black.  The packet structure is parsed with a small loop over packet
headers only (a few per hundred pixels); the bytes themselves are gathered with one numpy
fancy-index, so a 1024x512 RLE file decodes in a few tens of milliseconds.

Every malformed input raises :class:`~relightviewer.errors.FormatError` naming the file and the
problem, before allocating more memory than the file's size justifies.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError
from relightviewer.imageio.budget import check_image_size

__all__ = ["read_rgbe", "write_rgbe", "write_rgbe_bands", "decode_rgbe_bytes", "encode_rgbe_bytes", "float_to_rgbe",
           "rgbe_to_float"]

_RES_RE = re.compile(rb"^([-+])([XY]) +(\d+) +([-+])([XY]) +(\d+)\s*$")
_MAX_HEADER = 64 * 1024
_MAX_DIM = 1 << 20


# 2**(e - 136) for every exponent byte; exponent 0 means black.
_EXP_LUT = np.where(np.arange(256) == 0, 0.0, np.ldexp(1.0, np.arange(256) - 136)).astype(np.float32)


def rgbe_to_float(rgbe: np.ndarray) -> np.ndarray:
    """``(..., 4) uint8`` RGBE → ``(..., 3) float32``: ``mantissa * 2**(exponent - 136)``.

    This is the convention of Ward's and Walter's ``rgbe.c`` (used by OpenCV, stb_image and
    FreeImage); Radiance's own ``colr_color`` adds 0.5 to the mantissa.  The writer rounds to
    the nearest mantissa, so a round trip is within half a mantissa step (≤ 0.4 % of the
    pixel's largest channel).
    """
    rgbe = np.asarray(rgbe, dtype=np.uint8)
    scale = _EXP_LUT[rgbe[..., 3]]
    out = rgbe[..., :3].astype(np.float32)
    out *= scale[..., None]
    return out


def float_to_rgbe(rgb: np.ndarray, name: str = "") -> np.ndarray:
    """``(..., 3)`` linear float → ``(..., 4) uint8`` RGBE (Radiance ``setcolr``).

    Negative values are clamped to 0 (RGBE cannot hold them); values ≥ 2**127 saturate.
    Non-finite values are refused.
    """
    rgb = np.asarray(rgb, dtype=np.float32)
    if rgb.size and not (np.isfinite(rgb.min()) and np.isfinite(rgb.max())):  # flat reductions: fast
        raise InputError(f"{name + ': ' if name else ''}cannot write NaN or infinite values to an RGBE file")
    # channel by channel: reductions over a length-3 axis and (..., 3) float64 temporaries cost 15x more
    ch = [rgb[..., k] for k in range(3)]
    vmax = np.maximum(np.maximum(ch[0], ch[1]), ch[2])
    exp = np.frexp(vmax)[1]  # vmax = mant * 2**exp, mant in [0.5, 1)
    np.minimum(exp, 127, out=exp)
    valid = vmax > 1e-38
    exp[~valid] = 0
    scale = np.ldexp(256.0, -exp)  # float64: 2**(8 - exp) exactly
    scale[~valid] = 0.0
    out = np.empty(rgb.shape[:-1] + (4,), dtype=np.uint8)
    m = np.empty(vmax.shape)
    for k in range(3):  # negative values come out 0 (RGBE cannot hold them)
        np.multiply(ch[k], scale, out=m)
        m += 0.5
        np.floor(m, out=m)
        np.clip(m, 0.0, 255.0, out=m)
        out[..., k] = m
    exp += 128
    exp[~valid] = 0
    out[..., 3] = exp
    return out


def _parse_header(data: bytes, name: str) -> tuple[dict, int, tuple]:
    """Return (info, offset of pixel data, resolution tuple)."""
    info: dict = {"exposure": 1.0, "format": None, "lines": []}
    pos = 0
    saw_magic = False
    n = len(data)
    while True:
        if pos >= n or pos > _MAX_HEADER:
            if not saw_magic:
                raise FormatError(f"{name}: not a Radiance HDR file (no '#?RADIANCE' magic line)")
            raise FormatError(f"{name}: no resolution line (e.g. '-Y 512 +X 1024') found in the header")
        end = data.find(b"\n", pos, pos + _MAX_HEADER)
        if end < 0:
            if not saw_magic:
                raise FormatError(f"{name}: not a Radiance HDR file (no '#?RADIANCE' magic line)")
            raise FormatError(f"{name}: header is not terminated (truncated file or not a Radiance file)")
        line = data[pos:end].rstrip(b"\r")
        pos = end + 1
        if line.startswith(b"#?"):
            saw_magic = True
            continue
        nlines_seen = len(info["lines"])
        if not saw_magic and nlines_seen >= 8:
            raise FormatError(f"{name}: not a Radiance HDR file (no '#?RADIANCE' magic line)")
        if not line.strip():
            break  # blank line ends the header; the resolution line follows
        info["lines"].append(line.decode("latin-1"))
        key, sep, value = line.partition(b"=")
        if not sep:
            if not saw_magic and _RES_RE.match(line):
                raise FormatError(f"{name}: header has no blank line before the resolution line")
            continue  # comments and unknown lines are tolerated
        key = key.strip().upper()
        if key == b"FORMAT":
            info["format"] = value.strip().decode("latin-1")
        elif key == b"EXPOSURE":
            try:
                exposure = float(value.strip())
            except ValueError as exc:
                raise FormatError(f"{name}: bad EXPOSURE value {value.strip()!r}") from exc
            if not (np.isfinite(exposure) and exposure > 0):
                raise FormatError(f"{name}: EXPOSURE must be a positive number, got {exposure}")
            info["exposure"] *= exposure
            if not 1e-30 <= info["exposure"] <= 1e30:
                raise FormatError(f"{name}: the EXPOSURE values multiply to {info['exposure']:g}, outside "
                                  "1e-30..1e30 (a corrupt header)")
    if not saw_magic:
        raise FormatError(f"{name}: not a Radiance HDR file (no '#?RADIANCE' or '#?RGBE' magic line)")
    fmt = info["format"]
    if fmt is not None and fmt != "32-bit_rle_rgbe":
        raise FormatError(f"{name}: pixel format {fmt!r} is not supported (only 32-bit_rle_rgbe)")
    end = data.find(b"\n", pos, pos + 256)
    if end < 0:
        raise FormatError(f"{name}: missing or truncated resolution line")
    m = _RES_RE.match(data[pos:end].rstrip(b"\r"))
    if not m:
        raise FormatError(
            f"{name}: bad resolution line {data[pos:end][:40]!r} (expected e.g. '-Y 512 +X 1024')"
        )
    s1, a1, n1, s2, a2, n2 = m.groups()
    if a1 == a2:
        raise FormatError(f"{name}: resolution line names the {a1.decode()} axis twice")
    n1, n2 = int(n1), int(n2)
    if not (0 < n1 <= _MAX_DIM and 0 < n2 <= _MAX_DIM):
        raise FormatError(f"{name}: implausible image size {n1}x{n2} in the resolution line")
    return info, end + 1, (s1.decode(), a1.decode(), n1, s2.decode(), a2.decode(), n2)


def _decode_rle(buf: np.ndarray, raw: bytes, pos: int, nlines: int, width: int, name: str,
                y0: int = 0) -> tuple[np.ndarray, int]:
    """Decode ``nlines`` new-style RLE scanlines from ``pos`` into ``(nlines, width, 4) uint8``;
    returns them and the position after them (``y0``: the first line's number, for messages).

    A Python loop visits only packet headers (a few per hundred pixels) and records their
    positions; all validation of counts happens per byte plane.  The source index of every
    decoded byte is then built with two in-place cumulative sums (no per-byte Python work).
    """
    total = len(raw)
    heads: list[int] = []
    put = heads.append
    try:
        for y in range(y0, y0 + nlines):
            if raw[pos] != 2 or raw[pos + 1] != 2 or (raw[pos + 2] << 8 | raw[pos + 3]) != width:
                raise FormatError(f"{name}: scanline {y} has a bad run-length header (corrupt or mixed encoding)")
            pos += 4
            for c in range(4):
                remaining = width
                while remaining > 0:
                    b = raw[pos]
                    put(pos)
                    if b > 128:
                        remaining -= b - 128
                        pos += 2
                    elif b:
                        remaining -= b
                        pos += b + 1
                    else:
                        raise FormatError(f"{name}: zero-length run in scanline {y} (corrupt data)")
                if remaining:
                    raise FormatError(f"{name}: run overflows scanline {y} (channel {c})")
                if pos > total:
                    raise FormatError(f"{name}: truncated pixel data in scanline {y}")
    except IndexError:
        raise FormatError(f"{name}: truncated pixel data (scanline {y} of {nlines})") from None
    st = np.asarray(heads, dtype=np.int64)
    hb = buf[st].astype(np.int32)
    lit = (hb <= 128).astype(np.int32)
    cnt = np.where(lit == 1, hb, hb - 128)
    n = nlines * width * 4
    first = np.cumsum(cnt) - cnt
    # Within a packet the source index advances by 1 (literal) or 0 (repeat); at a packet start
    # it jumps to the packet's first data byte.  Both are expressed as a difference array.
    diff = np.zeros(n, dtype=np.int32)
    diff[first] = np.diff(lit, prepend=0)
    np.cumsum(diff, out=diff)
    last_src = st + 1 + lit * (cnt - 1)
    diff[first[0]] = st[0] + 1
    diff[first[1:]] = (st[1:] + 1) - last_src[:-1]
    np.cumsum(diff, out=diff)
    planes = buf[diff].reshape(nlines, 4, width)
    return planes.transpose(0, 2, 1), pos


def decode_rgbe_bytes(data: bytes, name: str = "<bytes>", apply_exposure: bool = True, *,
                      _release=None) -> tuple[np.ndarray, dict]:
    """Decode the bytes of a Radiance file.

    Returns ``(image, info)``: ``image`` is ``(H, W, 3) float32`` in standard orientation (row 0 at
    the top, column 0 at the left), divided by the product of the header's ``EXPOSURE=`` values
    when ``apply_exposure`` (so the result is the radiance before those exposures were applied);
    ``info`` has ``exposure``, ``format``, ``orientation`` and the raw header ``lines``.
    """
    info, pos, res = _parse_header(data, name)
    s1, a1, n1, s2, a2, n2 = res
    info["orientation"] = f"{s1}{a1} {n1} {s2}{a2} {n2}"
    total = len(data)
    buf = np.frombuffer(data, dtype=np.uint8)
    width = n2
    is_rle = (
        8 <= width <= 0x7FFF
        and pos + 4 <= total
        and data[pos] == 2
        and data[pos + 1] == 2
        and not (data[pos + 2] & 0x80)
    )
    min_bytes = n1 * (4 + 4 * 2 * -(-width // 127)) if is_rle else n1 * n2 * 4
    # The decoded float32 image, the uint8 RGBE planes and one chunk of temporaries.
    check_image_size(n2, n1, name, file_size=total)
    if is_rle:
        # Cheapest possible RLE scanline: 4 header bytes and 4 planes of ceil(W/127) repeat packets.
        if total - pos < min_bytes:
            raise FormatError(
                f"{name}: file too small for a {n2}x{n1} image ({total} bytes; truncated or bad size line)"
            )
    else:
        if total - pos < min_bytes:
            raise FormatError(
                f"{name}: truncated pixel data ({total - pos} of {min_bytes} bytes for {n2}x{n1} flat scanlines)"
            )
    # File order is (slow axis, fast axis); the result is (Y down, X right).  ``view`` is the
    # result seen in file order, so each decoded chunk of scanlines lands in place.
    out_h, out_w = (n2, n1) if a1 == "X" else (n1, n2)
    img = np.empty((out_h, out_w, 3), dtype=np.float32)
    sy = s1 if a1 == "Y" else s2
    sx = s2 if a2 == "X" else s1
    view = img
    if sx == "-":
        view = view[:, ::-1]
    if sy == "+":
        view = view[::-1]
    if a1 == "X":
        view = view.transpose(1, 0, 2)
    step = max(1, (1 << 19) // width)  # ~30 MB of decoder temporaries a band
    for y in range(0, n1, step):
        k = min(step, n1 - y)
        if is_rle:
            pix, pos = _decode_rle(buf, data, pos, k, width, name, y0=y)
        else:
            pix = buf[pos : pos + k * n2 * 4].reshape(k, n2, 4)
            pos += k * n2 * 4
            if np.any((pix[:, :, 0] == 1) & (pix[:, :, 1] == 1) & (pix[:, :, 2] == 1)):
                raise FormatError(f"{name}: old-style (pre-1991) run-length encoding is not supported")
        view[y : y + k] = rgbe_to_float(pix)
        del pix
        if _release is not None:
            _release(pos)
    del buf
    if apply_exposure and info["exposure"] != 1.0:
        img /= np.float32(info["exposure"])
    return img, info


def read_rgbe(path, apply_exposure: bool = True) -> tuple[np.ndarray, dict]:
    """Read a Radiance ``.hdr`` file; see :func:`decode_rgbe_bytes` for the result.

    The file is memory-mapped and the pages already decoded are released as the decoder moves
    on, so reading costs the float32 image and one band of file bytes, not the whole file too.
    """
    import mmap

    from relightviewer.imageio.atomic import check_input_file

    path = check_input_file(path, "an image file")
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size < (1 << 24):  # small files: one read
                data = f.read()
                return decode_rgbe_bytes(data, str(path), apply_exposure=apply_exposure)
            mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except FileNotFoundError as exc:
        raise InputError(f"{path}: no such file") from exc
    except IsADirectoryError as exc:
        raise InputError(f"{path}: is a folder, not an image file") from exc
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from exc
    try:
        return decode_rgbe_bytes(mm, str(path), apply_exposure=apply_exposure, _release=_releaser(mm))
    finally:
        try:
            mm.close()
        except BufferError:  # a view of it is still alive (an exception's frame): the GC closes it
            pass


def _releaser(mm):
    """``release(pos)``: drop the mapped pages before ``pos`` from this process (MADV_DONTNEED)."""
    import mmap

    advise = getattr(mm, "madvise", None)
    flag = getattr(mmap, "MADV_DONTNEED", None)
    page = mmap.PAGESIZE
    done = [0]

    def release(pos: int) -> None:
        end = (pos // page) * page
        if advise is None or flag is None or end <= done[0]:
            return
        try:
            advise(flag, done[0], end - done[0])
            done[0] = end
        except (OSError, ValueError):
            pass

    return release


def _rle_planes(planes: np.ndarray, line_head: bytes) -> bytes:
    """RLE scanlines of ``planes`` ``(H, 4, W) uint8``, the whole image at once: each line's
    4-byte head, then its four planes as packets (a repeat packet for each run of ≥ 4 equal bytes,
    split at 127; literal packets of ≤ 128 bytes between them)."""
    h, nc, w = planes.shape
    flat = planes.reshape(-1)
    n = flat.size
    eq = np.zeros(n, dtype=bool)  # eq[i]: byte i repeats byte i − 1 in the same plane
    np.equal(flat[1:], flat[:-1], out=eq[1:])
    eq[::w] = False
    # byte i is in a run of >= 4 iff a window of 4 equal bytes covers it
    win = np.zeros(n, dtype=bool)  # win[i]: bytes i..i+3 are equal (one plane)
    win[: n - 3] = eq[1 : n - 2] & eq[2 : n - 1] & eq[3:]
    run = win.copy()
    run[1:] |= win[:-1]
    run[2:] |= win[:-2]
    run[3:] |= win[:-3]
    # segments: a run of equal bytes, or a stretch of literals, never crossing a plane
    head = np.ones(n, dtype=bool)
    head[1:] = (run[1:] != run[:-1]) | (run[1:] & ~eq[1:])
    head[::w] = True
    seg_start = np.flatnonzero(head)
    seg_len = np.diff(np.append(seg_start, n))
    seg_run = run[seg_start]
    cap = np.where(seg_run, 127, 128)
    npk = -(-seg_len // cap)
    pk_seg = np.repeat(np.arange(seg_start.size), npk)
    k_in = np.arange(pk_seg.size) - (np.cumsum(npk) - npk)[pk_seg]
    pk_cap = cap[pk_seg]
    pk_start = seg_start[pk_seg] + k_in * pk_cap
    pk_len = np.minimum(pk_cap, seg_len[pk_seg] - k_in * pk_cap)
    pk_run = seg_run[pk_seg]
    size = np.where(pk_run, 2, 1 + pk_len)
    line = pk_start // (nc * w)
    off = np.cumsum(size) - size + 4 * (line + 1)  # 4 head bytes before each scanline
    total = int(size.sum()) + 4 * h
    out = np.empty(total, dtype=np.uint8)
    literal = np.ones(total, dtype=bool)
    line_sizes = np.bincount(line, size, minlength=h).astype(np.int64) + 4
    line_off = (np.cumsum(line_sizes) - line_sizes)[:, None] + np.arange(4)
    out[line_off] = np.frombuffer(line_head, dtype=np.uint8)
    literal[line_off] = False
    out[off] = np.where(pk_run, 128 + pk_len, pk_len).astype(np.uint8)
    literal[off] = False
    r_off = off[pk_run] + 1
    out[r_off] = flat[pk_start[pk_run]]
    literal[r_off] = False
    out[literal] = np.compress(~run, flat)  # literal bytes keep their order (compress: ~4x faster than flat[~run])
    return out.tobytes()


def _rle_plane(values: np.ndarray, out: bytearray) -> None:
    """Append the packets of one byte plane (1-D uint8) to ``out``: repeats for runs ≥ 4.

    The plane-by-plane reference of :func:`_rle_planes` (byte-identical; tests/hdr compares them)."""
    n = values.size
    change = np.flatnonzero(np.diff(values)) + 1
    run_starts = np.concatenate(([0], change))
    run_lens = np.diff(np.concatenate((run_starts, [n])))
    lit_start = 0
    tobytes = values.tobytes()
    for start, length in zip(run_starts[run_lens >= 4].tolist(), run_lens[run_lens >= 4].tolist()):
        _literals(tobytes, lit_start, start, out)
        v = tobytes[start]
        while length > 0:
            k = min(length, 127)
            out.append(128 + k)
            out.append(v)
            length -= k
            start += k
        lit_start = start
    _literals(tobytes, lit_start, n, out)


def _literals(data: bytes, start: int, stop: int, out: bytearray) -> None:
    while start < stop:
        k = min(stop - start, 128)
        out.append(k)
        out += data[start : start + k]
        start += k


def _header_bytes(h: int, w: int, exposure: float | None) -> bytes:
    header = b"#?RADIANCE\n# written by relightviewer\nFORMAT=32-bit_rle_rgbe\n"
    if exposure is not None:
        header += f"EXPOSURE={exposure:g}\n".encode()
    return header + f"\n-Y {h} +X {w}\n".encode()


def _encode_rows(image: np.ndarray, rle: bool = True) -> bytes:
    """The pixel bytes of ``(k, W, 3)`` rows (RLE scanlines when ``rle`` and 8 ≤ W ≤ 32767)."""
    w = image.shape[1]
    pix = float_to_rgbe(image)
    if not rle or not (8 <= w <= 0x7FFF):
        return pix.tobytes()
    line_head = bytes((2, 2, w >> 8, w & 0xFF))
    planes = np.ascontiguousarray(pix.transpose(0, 2, 1))  # (k, 4, W)
    del pix
    return _rle_planes(planes, line_head)


def encode_rgbe_bytes(image: np.ndarray, exposure: float | None = None, rle: bool = True) -> bytes:
    """Encode ``(H, W, 3)`` linear float radiance as Radiance file bytes (``-Y H +X W``)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"RGBE needs an (H, W, 3) image, got shape {image.shape}")
    h, w = image.shape[:2]
    return _header_bytes(h, w, exposure) + _encode_rows(image, rle)


def write_rgbe(path, image: np.ndarray, exposure: float | None = None) -> None:
    """Write ``image`` as an RLE Radiance file at ``path`` (atomically: temp file + rename).

    Large images are encoded in bands of rows (:func:`write_rgbe_bands`), so the encoder's
    buffers stay a few tens of MB whatever the image's size; the bytes are the same."""
    from relightviewer.imageio.atomic import finite_for_writing

    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise InputError(f"RGBE needs an (H, W, 3) image, got shape {image.shape}")
    if image.nbytes <= _BAND_BYTES:
        from relightviewer.imageio.atomic import atomic_write_bytes

        image = finite_for_writing(path, image)
        atomic_write_bytes(Path(path), encode_rgbe_bytes(image, exposure=exposure))
        return
    h, w = image.shape[:2]
    step = max(1, _BAND_BYTES // (w * 12))
    write_rgbe_bands(path, h, w, (image[y : y + step] for y in range(0, h, step)), exposure=exposure)


#: Bytes of float32 rows that :func:`write_rgbe` encodes at once.
_BAND_BYTES = 32 << 20


def write_rgbe_bands(path, height: int, width: int, bands, exposure: float | None = None) -> None:
    """Write an RLE Radiance file from ``bands``, an iterable of ``(k, width, 3)`` row bands
    from the top that add up to ``height`` rows, atomically (nothing is left on failure).

    Memory is one band and its encoding: a probe of any size is written in the memory of its
    bands.  A band holding NaN or infinite values stops the write (InputError naming ``path``).
    """
    from relightviewer.imageio.atomic import atomic_write_with, finite_for_writing

    height, width = int(height), int(width)

    def _write(tmp: str) -> None:
        done = 0
        with open(tmp, "wb") as f:
            f.write(_header_bytes(height, width, exposure))
            for band in bands:
                band = finite_for_writing(path, np.asarray(band))
                if band.ndim != 3 or band.shape[1:] != (width, 3) or done + band.shape[0] > height:
                    raise InputError(f"{path}: a band of shape {band.shape} does not fit a {width}x{height} image "
                                     f"after {done} rows")
                f.write(_encode_rows(band))
                done += band.shape[0]
        if done != height:
            raise InputError(f"{path}: {done} of {height} rows were given")

    atomic_write_with(Path(path), _write)


def _is_rgbe(path: os.PathLike) -> bool:  # used by format sniffing
    with open(path, "rb") as f:
        return f.read(2) == b"#?"
