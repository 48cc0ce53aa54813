"""Radiance RGBE reader/writer: round trips, header quirks, orientations, bad input."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from relightviewer.errors import FormatError, RelightError
from relightviewer.imageio import read_image, write_image
from relightviewer.imageio.rgbe import (
    decode_rgbe_bytes,
    encode_rgbe_bytes,
    float_to_rgbe,
    read_rgbe,
    rgbe_to_float,
)


def _hdr_image(h=17, w=40, seed=0):
    rng = np.random.default_rng(seed)
    img = np.exp(rng.normal(0, 3, (h, w, 3))).astype(np.float32)
    img[0, :5] = 0.0  # black pixels
    img[1, :20] = img[1, 0]  # a run, so RLE repeat packets are exercised
    img[2, 3] = 1e5  # a sun brighter than float16
    return img


def _rel_err(a, b):
    """Error relative to each pixel's largest channel (RGBE's shared exponent)."""
    return np.abs(a - b) / np.maximum(b.max(axis=-1, keepdims=True), 1e-30)


def test_round_trip_within_mantissa_precision(tmp_path):
    img = _hdr_image()
    write_image(tmp_path / "a.hdr", img)
    back = read_image(tmp_path / "a.hdr")
    assert back.shape == img.shape and back.dtype == np.float32
    assert _rel_err(back, img).max() <= 0.5 / 128 + 1e-7
    assert np.all(back[0, :5] == 0)
    assert back[2, 3].max() > 65504


def test_rle_is_smaller_than_flat_for_runs():
    img = np.ones((8, 64, 3), np.float32)
    assert len(encode_rgbe_bytes(img)) < len(encode_rgbe_bytes(img, rle=False)) / 5


def test_flat_and_rle_decode_identically():
    img = _hdr_image(5, 33)
    a, _ = decode_rgbe_bytes(encode_rgbe_bytes(img, rle=True))
    b, _ = decode_rgbe_bytes(encode_rgbe_bytes(img, rle=False))
    np.testing.assert_array_equal(a, b)


def test_narrow_images_are_written_flat_and_read_back():
    img = _hdr_image(3, 5)
    back, _ = decode_rgbe_bytes(encode_rgbe_bytes(img))
    assert _rel_err(back, img).max() <= 0.5 / 128 + 1e-7


def test_rgbe_encoding_extremes():
    v = np.array([[0, 0, 0], [1e-40, 0, 0], [1e30, 1, 0], [0.5, 0.25, 0.125]], np.float32)
    back = rgbe_to_float(float_to_rgbe(v))
    assert np.all(back[0] == 0) and np.all(back[1] == 0)
    assert abs(back[2, 0] / 1e30 - 1) < 0.01
    np.testing.assert_allclose(back[3], v[3], rtol=1e-6)


def _file(body: bytes, header: bytes = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", res: bytes = b"-Y 2 +X 3"):
    return header + b"\n" + res + b"\n" + body


def _pixels_2x3():
    # Six distinct pixels, flat scanlines, in file order.
    rgbe = np.array(
        [[[128, 0, 0, 129], [0, 128, 0, 129], [0, 0, 128, 129]], [[64, 0, 0, 129], [0, 64, 0, 129], [0, 0, 64, 129]]],
        np.uint8,
    )
    return rgbe, rgbe_to_float(rgbe)


@pytest.mark.parametrize(
    "res, transform",
    [
        (b"-Y 2 +X 3", lambda a: a),
        (b"+Y 2 +X 3", lambda a: a[::-1]),
        (b"-Y 2 -X 3", lambda a: a[:, ::-1]),
        (b"+Y 2 -X 3", lambda a: a[::-1, ::-1]),
        (b"+X 2 -Y 3", lambda a: a.transpose(1, 0, 2)),
        (b"+X 2 +Y 3", lambda a: a.transpose(1, 0, 2)[::-1]),
        (b"-X 2 -Y 3", lambda a: a.transpose(1, 0, 2)[:, ::-1]),
        (b"-X 2 +Y 3", lambda a: a.transpose(1, 0, 2)[::-1, ::-1]),
    ],
)
def test_all_eight_orientations(res, transform):
    """File order is (slow, fast); the result is always row 0 = top (+Y), column 0 = left (−X)."""
    rgbe, floats = _pixels_2x3()
    img, info = decode_rgbe_bytes(_file(rgbe.tobytes(), res=res))
    np.testing.assert_array_equal(img, transform(floats))
    assert info["orientation"].replace(" ", "") == res.decode().replace(" ", "")


def test_header_quirks_of_real_files():
    rgbe, floats = _pixels_2x3()
    header = (
        b"VIEW= -vtv -vp 0 0 0\n#?RADIANCE\n#?RADIANCE\nGAMMA=1\nPRIMARIES=0 0 0 0 0 0 0 0\n"
        b"# Made with Adobe Photoshop\nSOFTWARE=x\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=2\nEXPOSURE=4\n"
    )
    data = _file(rgbe.tobytes(), header=header) + b"trailing garbage \x00\x01"
    img, info = decode_rgbe_bytes(data)
    assert info["exposure"] == 8.0
    np.testing.assert_allclose(img, floats / 8.0)
    raw, _ = decode_rgbe_bytes(data, apply_exposure=False)
    np.testing.assert_allclose(raw, floats)


def test_windows_line_endings_in_header():
    rgbe, floats = _pixels_2x3()
    data = b"#?RADIANCE\r\nFORMAT=32-bit_rle_rgbe\r\n\r\n-Y 2 +X 3\r\n" + rgbe.tobytes()
    np.testing.assert_array_equal(decode_rgbe_bytes(data)[0], floats)


def _valid_rle(h=4, w=16):
    return encode_rgbe_bytes(_hdr_image(h, w))


BAD_FILES = {
    "empty": b"",
    "not radiance": b"P6\n3 2\n255\n" + bytes(18),
    "png bytes": b"\x89PNG\r\n\x1a\n" + bytes(64),
    "no resolution line": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n",
    "no blank line": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n-Y 2 +X 3\n" + bytes(24),
    "bad resolution": b"#?RADIANCE\n\n-Y two +X 3\n" + bytes(24),
    "axis twice": b"#?RADIANCE\n\n-Y 2 +Y 3\n" + bytes(24),
    "zero size": b"#?RADIANCE\n\n-Y 0 +X 3\n",
    "xyze format": b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 2 +X 3\n" + bytes(24),
    "bad exposure": b"#?RADIANCE\nEXPOSURE=abc\n\n-Y 2 +X 3\n" + bytes(24),
    "negative exposure": b"#?RADIANCE\nEXPOSURE=-1\n\n-Y 2 +X 3\n" + bytes(24),
    "huge claim": b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n" + bytes(1000),
    "huge claim rle": b"#?RADIANCE\n\n-Y 100000 +X 100000\n" + b"\x02\x02\x01\x00" * 250,
    "truncated flat": _file(bytes(23)),
    "truncated rle": _valid_rle()[:-7],
    "truncated after header": _valid_rle()[: _valid_rle().index(b"+X 16\n") + 6 + 3],
    "old-style rle": _file(bytes([1, 1, 1, 5]) + bytes(20)),
}


def _overflowing_run():
    head = b"#?RADIANCE\n\n-Y 1 +X 8\n"
    return head + bytes([2, 2, 0, 8]) + bytes([128 + 9, 7]) + bytes([128 + 8, 7]) * 3


def _zero_length_run():
    head = b"#?RADIANCE\n\n-Y 1 +X 8\n"
    return head + bytes([2, 2, 0, 8, 0]) + bytes([128 + 8, 7]) * 4


def _wrong_scanline_width():
    head = b"#?RADIANCE\n\n-Y 2 +X 8\n"
    line = bytes([128 + 8, 7]) * 4
    return head + bytes([2, 2, 0, 8]) + line + bytes([2, 2, 0, 9]) + line


BAD_FILES["run overflows scanline"] = _overflowing_run()
BAD_FILES["zero-length run"] = _zero_length_run()
BAD_FILES["scanline width mismatch"] = _wrong_scanline_width()


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_files_are_refused_quickly_with_the_file_name(name, tmp_path):
    path = tmp_path / "bad.hdr"
    path.write_bytes(BAD_FILES[name])
    start = time.perf_counter()
    with pytest.raises(RelightError) as err:
        read_rgbe(path)
    assert time.perf_counter() - start < 1.0  # refused without decoding/allocating 10^10 pixels
    assert "bad.hdr" in str(err.value)
    assert "\n" not in str(err.value)


def test_overflow_message_names_the_problem():
    with pytest.raises(FormatError, match="overflows"):
        decode_rgbe_bytes(_overflowing_run(), "x.hdr")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_files_decode_or_raise_relight_error(data):
    """Any corruption of a valid file gives a correctly shaped finite image or a RelightError."""
    original = bytearray(_valid_rle(4, 16))
    n_mut = data.draw(st.integers(1, 8))
    for _ in range(n_mut):
        kind = data.draw(st.sampled_from(["flip", "delete", "insert", "truncate"]))
        pos = data.draw(st.integers(0, max(len(original) - 1, 0)))
        if kind == "flip" and original:
            original[pos] = data.draw(st.integers(0, 255))
        elif kind == "delete" and original:
            del original[pos]
        elif kind == "insert":
            original.insert(pos, data.draw(st.integers(0, 255)))
        else:
            del original[pos:]
    try:
        img, info = decode_rgbe_bytes(bytes(original), "mutated.hdr")
    except RelightError as exc:
        assert "mutated.hdr" in str(exc)
        return
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.float32
    assert np.all(np.isfinite(img))
    h, w = int(info["orientation"].split()[1]), int(info["orientation"].split()[3])
    assert img.shape[:2] in ((h, w), (w, h))


def test_shared_probes_decode_and_match_an_independent_decoder(probe_files):
    cv2 = pytest.importorskip("cv2")
    for path in probe_files:
        img = read_image(path)
        assert img.shape == (512, 1024, 3)
        assert np.all(np.isfinite(img)) and img.min() >= 0
        ref = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)[..., ::-1]
        # Same convention as Ward/Walter rgbe.c: bit-exact.
        np.testing.assert_array_equal(img, ref, err_msg=str(path))


def test_shared_probes_match_imageio_freeimage_free_path(probe_files):
    """A second independent check: re-encode with our writer and decode with OpenCV."""
    cv2 = pytest.importorskip("cv2")
    img = read_image(probe_files[0])
    data = encode_rgbe_bytes(img)
    arr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)[..., ::-1]
    assert _rel_err(arr, img).max() <= 0.5 / 128 + 1e-7


def test_sun_probe_keeps_values_above_float16(shared_data):
    img = read_image(shared_data / "probes" / "rooitou_park_1k.hdr")
    assert img.max() > 65504
