"""KTX 2.0 mip-mapped cube maps (``.ktx2``), as Filament, three.js and glTF viewers load them.

A glossy probe for an engine is one cube texture whose mip levels are the prefiltered roughness
levels: :func:`write_ktx2_cube` stores such a chain uncompressed as
``VK_FORMAT_R16G16B16A16_SFLOAT`` (default) or ``VK_FORMAT_R32G32B32A32_SFLOAT``, following the
KTX 2.0 specification (Khronos, ``ktxspec.v2``):

* the 80-byte header: identifier ``«KTX 20»\\r\\n\\x1a\\n``, ``vkFormat``, ``typeSize`` (2 or 4),
  ``pixelWidth = pixelHeight = N``, ``pixelDepth = 0``, ``layerCount = 0``, ``faceCount = 6``,
  ``levelCount`` and ``supercompressionScheme = 0``, then the index of the data format
  descriptor (DFD) and key/value data (no supercompression global data);
* the level index, level 0 (the largest, ``N``) first, level ``p`` of side ``N >> p``; the level
  data itself is stored smallest level first, each level starting on a multiple of
  ``lcm(texel block size, 4)`` (8 bytes for RGBA16F, 16 for RGBA32F), faces +X, −X, +Y, −Y,
  +Z, −Z, rows tightly packed;
* a Basic Data Format Descriptor: colour model RGBSDA, BT.709 primaries, linear transfer, one
  16- or 32-bit signed float sample per channel R, G, B, A (sample bounds −1.0 and 1.0 as
  float32 bits), ``bytesPlane0`` = the texel size;
* key/value data: ``KTXwriter`` and ``relightviewer.roughness`` (the roughness of each level).

Faces are the project's GL cube faces unchanged (they upload to a GL/Vulkan cube sampler as
they are, first row = top, the orientation ``rd`` the specification requires).  Alpha is 1.
A half-float file cannot hold more than 65504: brighter texels (a sun) are clamped to it and
the caller is told how many (:class:`Ktx2Cube` ``clamped``); NaN and infinity are refused.

:func:`read_ktx2_cube` reads such a file back (any uncompressed RGBA float cube), checking the
structure as it goes: it is the test's independent reader of the layout.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError

__all__ = ["IDENTIFIER", "VK_FORMAT_R16G16B16A16_SFLOAT", "VK_FORMAT_R32G32B32A32_SFLOAT", "KTX2_FORMATS",
           "Ktx2Cube", "check_cube_size", "write_ktx2_cube", "read_ktx2_cube", "ktx2_cube_bytes"]

IDENTIFIER = b"\xabKTX 20\xbb\r\n\x1a\n"
VK_FORMAT_R16G16B16A16_SFLOAT = 97
VK_FORMAT_R32G32B32A32_SFLOAT = 109
#: Format name (``--ktx-format``) → (vkFormat, bytes per channel).
KTX2_FORMATS = {"rgba16f": (VK_FORMAT_R16G16B16A16_SFLOAT, 2), "rgba32f": (VK_FORMAT_R32G32B32A32_SFLOAT, 4)}
_HEADER = struct.Struct("<12s9I")  # identifier, vkFormat ... supercompressionScheme (48 bytes)
_INDEX = struct.Struct("<4I2Q")  # dfd offset/length, kvd offset/length, sgd offset/length (32 bytes)
_LEVEL = struct.Struct("<3Q")
_HALF_MAX = 65504.0
# Khronos Data Format descriptor constants (khr_df.h)
_MODEL_RGBSDA, _PRIMARIES_BT709, _TRANSFER_LINEAR = 1, 1, 1
_FLOAT, _SIGNED = 0x80, 0x40  # sample qualifiers (the top bits of channelType)
_CHANNELS = (0, 1, 2, 15)  # R, G, B, A
_ONE, _MINUS_ONE = 0x3F800000, 0xBF800000  # sampleUpper / sampleLower of a signed float sample


@dataclass
class Ktx2Cube:
    """A mip-mapped cube: ``levels[p]`` is ``(6, N >> p, N >> p, 4)`` float32 (faces +X ... −Z).

    ``vk_format`` is the stored format, ``metadata`` the key/value pairs (text values decoded),
    ``clamped`` the number of texels a half-float write clamped at 65504.
    """

    levels: list[np.ndarray]
    vk_format: int = VK_FORMAT_R16G16B16A16_SFLOAT
    metadata: dict[str, str] = field(default_factory=dict)
    clamped: int = 0


def check_cube_size(size: int, level_count: int, what: str = "the cube face") -> None:
    """A KTX2 mip chain needs a power-of-two face side with room for every level (side ≥ 2^(levels−1))."""
    if size < 1 or size & (size - 1):
        raise InputError(f"{what} side must be a power of two for a mip-mapped KTX2 cube (each level halves it), "
                         f"got {size}")
    if size < 1 << (level_count - 1):
        raise InputError(f"{what} side {size} is too small for {level_count} mip levels (at least "
                         f"{1 << (level_count - 1)})")


def _dfd(channel_bytes: int) -> bytes:
    bits = 8 * channel_bytes
    block = struct.pack("<IIBBBBBBBB8B", 0, 2 | (24 + 16 * 4) << 16, _MODEL_RGBSDA, _PRIMARIES_BT709,
                        _TRANSFER_LINEAR, 0, 0, 0, 0, 0, 4 * channel_bytes, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
    for i, channel in enumerate(_CHANNELS):
        word0 = (i * bits) | (bits - 1) << 16 | (channel | _FLOAT | _SIGNED) << 24
        block += struct.pack("<IIII", word0, 0, _MINUS_ONE, _ONE)
    return struct.pack("<I", 4 + len(block)) + block


def _kvd(metadata: dict[str, str]) -> bytes:
    out = b""
    for key in sorted(metadata):  # the specification asks for the keys sorted by their bytes
        kv = key.encode() + b"\0" + metadata[key].encode() + b"\0"
        out += struct.pack("<I", len(kv)) + kv + b"\0" * (-len(kv) % 4)
    return out


def _as_rgba(level: np.ndarray) -> np.ndarray:
    level = np.asarray(level, dtype=np.float32)
    if level.ndim != 4 or level.shape[0] != 6 or level.shape[1] != level.shape[2] or level.shape[3] not in (3, 4):
        raise InputError(f"a KTX2 cube level must be (6, N, N, 3|4), got {level.shape}")
    if level.shape[3] == 3:
        level = np.concatenate([level, np.ones(level.shape[:3] + (1,), np.float32)], axis=-1)
    return level


def ktx2_cube_bytes(levels, fmt: str = "rgba16f", metadata: dict[str, str] | None = None) -> tuple[bytes, int]:
    """The file's bytes for ``levels`` (level 0 first, sides halving) and how many texels were clamped."""
    if fmt not in KTX2_FORMATS:
        raise InputError(f"unknown KTX2 format {fmt!r}; use {' or '.join(KTX2_FORMATS)}")
    vk_format, channel_bytes = KTX2_FORMATS[fmt]
    levels = [_as_rgba(v) for v in levels]
    if not levels:
        raise InputError("a KTX2 cube needs at least one level")
    n = levels[0].shape[1]
    check_cube_size(n, len(levels))
    for p, level in enumerate(levels):
        if level.shape[1] != n >> p:
            raise InputError(f"KTX2 mip level {p} must be {n >> p}² per face (level 0 is {n}²), got "
                             f"{level.shape[1]}²")  # fmt: skip
        if not np.isfinite(level).all():
            raise InputError(f"KTX2 mip level {p} holds NaN or infinite values; nothing was written")
    clamped = 0
    data = []
    for level in levels:
        if channel_bytes == 2:
            over = np.abs(level) > _HALF_MAX
            clamped += int(np.count_nonzero(over.any(axis=-1)))
            level = np.clip(level, -_HALF_MAX, _HALF_MAX).astype("<f2")
        else:
            level = level.astype("<f4")
        data.append(np.ascontiguousarray(level).tobytes())
    meta = {"KTXwriter": _writer(), **(metadata or {})}
    dfd, kvd = _dfd(channel_bytes), _kvd(meta)
    dfd_offset = _HEADER.size + _INDEX.size + _LEVEL.size * len(levels)
    kvd_offset = dfd_offset + len(dfd)
    align = int(np.lcm(4 * channel_bytes, 4))
    pos = kvd_offset + len(kvd)
    offsets = [0] * len(levels)
    body = b""
    for p in reversed(range(len(levels))):  # the smallest level first
        pad = -pos % align
        body += b"\0" * pad
        pos += pad
        offsets[p] = pos
        body += data[p]
        pos += len(data[p])
    header = _HEADER.pack(IDENTIFIER, vk_format, channel_bytes, n, n, 0, 0, 6, len(levels), 0)
    index = _INDEX.pack(dfd_offset, len(dfd), kvd_offset, len(kvd), 0, 0)
    level_index = b"".join(_LEVEL.pack(offsets[p], len(data[p]), len(data[p])) for p in range(len(levels)))
    return header + index + level_index + dfd + kvd + body, clamped


def _writer() -> str:
    try:
        from importlib.metadata import version

        return f"relightviewer {version('relightviewer')}"
    except Exception:  # not installed as a distribution (a source checkout)
        return "relightviewer"


def write_ktx2_cube(path, levels, fmt: str = "rgba16f", metadata: dict[str, str] | None = None) -> int:
    """Write a mip-mapped cube atomically (see the module doc); returns the texels clamped at 65504."""
    from relightviewer.imageio.atomic import atomic_write_bytes

    blob, clamped = ktx2_cube_bytes(levels, fmt, metadata)
    atomic_write_bytes(path, blob)
    return clamped


def read_ktx2_cube(path) -> Ktx2Cube:
    """Read an uncompressed RGBA16F/RGBA32F KTX2 cube, checking its header, index, DFD and level
    offsets; FormatError naming the file for anything else."""
    from relightviewer.imageio.atomic import check_input_file

    path = check_input_file(path, "a KTX2 file")
    blob = Path(path).read_bytes()

    def bad(why: str) -> FormatError:
        return FormatError(f"{path}: not a KTX2 cube this reader takes ({why})")

    if len(blob) < _HEADER.size + _INDEX.size or blob[:12] != IDENTIFIER:
        raise bad("no KTX 2.0 identifier")
    _, vk_format, type_size, width, height, depth, layers, faces, level_count, scheme = _HEADER.unpack_from(blob)
    formats = {v: c for v, c in KTX2_FORMATS.values()}
    if vk_format not in formats or type_size != formats[vk_format]:
        raise bad(f"vkFormat {vk_format}, typeSize {type_size}")
    if faces != 6 or width != height or depth != 0 or layers != 0 or scheme != 0 or level_count < 1:
        raise bad(f"{width}x{height}x{depth}, {layers} layers, {faces} faces, {level_count} levels, "
                  f"supercompression {scheme}")
    if level_count > width.bit_length():
        raise bad(f"{level_count} levels for a {width}² face")
    dfd_offset, dfd_length, kvd_offset, kvd_length, sgd_offset, sgd_length = _INDEX.unpack_from(blob, _HEADER.size)
    channel_bytes = formats[vk_format]
    if blob[dfd_offset:dfd_offset + dfd_length] != _dfd(channel_bytes) or kvd_offset != dfd_offset + dfd_length:
        raise bad("the data format descriptor does not describe RGBA signed floats of this vkFormat")
    if sgd_length != 0:
        raise bad("supercompression global data")
    metadata: dict[str, str] = {}
    pos, end = kvd_offset, kvd_offset + kvd_length
    while pos < end:
        (length,) = struct.unpack_from("<I", blob, pos)
        kv = blob[pos + 4:pos + 4 + length]
        key, _, value = kv.partition(b"\0")
        metadata[key.decode(errors="replace")] = value.rstrip(b"\0").decode(errors="replace")
        pos += 4 + length + (-length % 4)
    align = int(np.lcm(4 * channel_bytes, 4))
    dtype = "<f2" if channel_bytes == 2 else "<f4"
    levels = []
    for p in range(level_count):
        offset, length, raw = _LEVEL.unpack_from(blob, _HEADER.size + _INDEX.size + _LEVEL.size * p)
        n = max(1, width >> p)
        want = 6 * n * n * 4 * channel_bytes
        if length != want or raw != want or offset % align or offset + length > len(blob):
            raise bad(f"level {p}: offset {offset}, {length} bytes (want {want}, aligned to {align})")
        levels.append(np.frombuffer(blob, dtype, 6 * n * n * 4, offset).reshape(6, n, n, 4).astype(np.float32))
    offsets = [_LEVEL.unpack_from(blob, _HEADER.size + _INDEX.size + _LEVEL.size * p)[0] for p in range(level_count)]
    if offsets != sorted(offsets, reverse=True):
        raise bad("mip levels not stored smallest first")
    return Ktx2Cube(levels, vk_format, metadata)
