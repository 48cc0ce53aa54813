"""Mutation tests of the EXR and PNG readers (issue 14; the RGBE reader's is in test_imageio_rgbe.py).

A small valid file is corrupted by a few random byte flips, deletions, insertions and
truncations; reading it must give a finite ``(H, W, 3) float32`` image or a
:class:`~relightviewer.errors.RelightError` naming the file — never another exception, a hang or a
huge allocation (the declared size is checked against the memory budget first).
"""

from __future__ import annotations

import os
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from relightviewer.errors import RelightError
from relightviewer.imageio import read_image, write_image

_DIR = Path(tempfile.mkdtemp(prefix="rv-mutate-"))


def _valid(name: str) -> bytes:
    rng = np.random.default_rng(5)
    path = _DIR / name
    if path.suffix == ".exr":
        img = np.exp(rng.normal(0, 2, (6, 9, 3))).astype(np.float32)
        img[0, 0] = 1e5  # beyond float16
        write_image(path, img)
    else:
        write_image(path, (rng.random((6, 9, 3)) * 255).astype(np.uint8))
    return path.read_bytes()


_ORIGINALS = {suffix: _valid(f"valid{suffix}") for suffix in (".exr", ".png")}


_BIG = [b"\x7f\xff\xff\xff", b"\x00\x01\x86\xa0", b"\xff\xff\xff\xff"]


def _mutate(data, original: bytes) -> bytes:
    out = bytearray(original)
    for _ in range(data.draw(st.integers(1, 6))):
        kind = data.draw(st.sampled_from(["flip", "delete", "insert", "truncate", "big"]))
        pos = data.draw(st.integers(0, max(len(out) - 1, 0)))
        if kind == "flip" and out:
            out[pos] = data.draw(st.integers(0, 255))
        elif kind == "delete" and out:
            del out[pos]
        elif kind == "insert":
            out.insert(pos, data.draw(st.integers(0, 255)))
        elif kind == "big" and len(out) >= pos + 4:  # a large 32-bit value: sizes, offsets, counts
            out[pos : pos + 4] = data.draw(st.sampled_from(_BIG))
        else:
            del out[pos:]
    return bytes(out)


def _check(path: Path) -> None:
    try:
        img = read_image(path)
    except RelightError as exc:
        assert str(path) in str(exc) or path.name in str(exc), str(exc)
        return
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.float32
    assert img.shape[0] * img.shape[1] <= 1 << 22  # a mutated header never buys a huge image silently
    assert np.all(np.isfinite(img))


@pytest.mark.parametrize("suffix", [".exr", ".png"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_files_decode_or_raise_relight_error(suffix, data, capfd):
    path = _DIR / f"mutated{suffix}"
    path.write_bytes(_mutate(data, _ORIGINALS[suffix]))
    capfd.readouterr()
    _check(path)
    out, err = capfd.readouterr()  # the library's own lines (OpenEXR prints on stdout) are not the user's
    assert not out.strip() and not err.strip(), (out, err)


def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")


@pytest.mark.parametrize("width, height", [(100000, 100000), (16384, 8192), (1 << 30, 1)])
def test_png_declaring_a_huge_size_is_refused_before_decoding(width, height):
    """A PNG whose header claims far more pixels than it holds (Pillow's DecompressionBombError,
    or within Pillow's limit but over the memory budget) is one RelightError."""
    ihdr = width.to_bytes(4, "big") + height.to_bytes(4, "big") + bytes([8, 2, 0, 0, 0])
    data = (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", zlib.compress(b"\0" * 64))
            + _png_chunk(b"IEND", b""))
    path = _DIR / f"bomb_{width}x{height}.png"
    path.write_bytes(data)
    with pytest.raises(RelightError, match=path.name):
        read_image(path)


def teardown_module(module):
    for p in _DIR.iterdir():
        os.unlink(p)
    os.rmdir(_DIR)
