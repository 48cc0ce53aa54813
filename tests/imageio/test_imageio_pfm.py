"""Portable Float Map read/write (relightviewer.imageio.pfm) and its place in the dispatch."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.errors import FormatError, InputError
from relightviewer.imageio import read_image, read_image_info, sniff_format, write_image
from relightviewer.imageio.pfm import decode_pfm_bytes, encode_pfm_bytes, read_pfm, write_pfm


def _image(h=5, w=7):
    rng = np.random.default_rng(0)
    img = (rng.random((h, w, 3)) * 1e3).astype(np.float32)
    img[0, 0] = (1e5, 70000.0, 3e-8)  # a sun above float16, a tiny value
    return img


def test_round_trip_exact_and_layout(tmp_path):
    img = _image()
    write_pfm(tmp_path / "a.pfm", img)
    data = (tmp_path / "a.pfm").read_bytes()
    assert data.startswith(b"PF\n7 5\n-1.0\n")
    # rows bottom to top, little-endian RGB interleaved
    first = np.frombuffer(data, "<f4", count=7 * 3, offset=len(b"PF\n7 5\n-1.0\n")).reshape(7, 3)
    np.testing.assert_array_equal(first, img[-1])
    back, info = read_pfm(tmp_path / "a.pfm")
    np.testing.assert_array_equal(back, img)
    assert back.dtype == np.float32 and info == {"channels": 3, "scale": 1.0, "byte_order": "little"}


def test_big_endian_grey_and_odd_whitespace():
    vals = np.array([[1.0, 2.0], [3.0, 4.0]], np.float32)  # file order: bottom row first
    data = b"Pf\t2   2\r\n 2.5\n" + vals.astype(">f4").tobytes()
    img, info = decode_pfm_bytes(data)
    assert info == {"channels": 1, "scale": 2.5, "byte_order": "big"}
    np.testing.assert_array_equal(img[..., 0], vals[::-1])
    np.testing.assert_array_equal(img[..., 0], img[..., 2])


def test_dispatch_by_magic_and_suffix(tmp_path):
    img = _image(2, 1)
    write_image(tmp_path / "probe.pfm", img)
    assert sniff_format(tmp_path / "probe.pfm") == "pfm"
    (tmp_path / "renamed.hdr").write_bytes((tmp_path / "probe.pfm").read_bytes())
    np.testing.assert_array_equal(read_image(tmp_path / "renamed.hdr"), img)  # the bytes decide
    _, info = read_image_info(tmp_path / "probe.pfm")
    assert info["format"] == "pfm"
    write_image(tmp_path / "one.pfm", np.full((1, 1, 3), 0.5, np.float32))
    assert read_image(tmp_path / "one.pfm").shape == (1, 1, 3)
    with pytest.raises(InputError, match="no write options"):
        write_image(tmp_path / "h.pfm", img, half=True)


def test_bad_files_refused(tmp_path):
    with pytest.raises(FormatError, match="truncated"):
        decode_pfm_bytes(encode_pfm_bytes(_image())[:-4])
    with pytest.raises(FormatError, match="not a PFM"):
        decode_pfm_bytes(b"PF\nseven 5\n-1\n")
    with pytest.raises(FormatError, match="non-zero"):
        decode_pfm_bytes(b"PF\n1 1\n0\n" + bytes(12))
    with pytest.raises(FormatError, match="empty"):
        decode_pfm_bytes(b"PF\n0 1\n-1\n")
    with pytest.raises(Exception, match="GiB|budget|memory"):
        decode_pfm_bytes(b"PF\n100000 100000\n-1\n" + bytes(64))
    nan = (tmp_path / "nan.pfm")
    nan.write_bytes(b"PF\n1 1\n-1\n" + np.array([np.nan, 0, 0], "<f4").tobytes())
    with pytest.raises(FormatError, match="NaN"):
        read_image(nan)
    bad = _image()
    bad[1, 1, 1] = np.inf
    with pytest.raises(InputError):
        write_pfm(tmp_path / "inf.pfm", bad)
    assert not (tmp_path / "inf.pfm").exists()


def test_probe_convert_writes_and_reads_pfm(tmp_path):
    from relightviewer.cli import main

    ll = np.ones((8, 16, 3), np.float32)
    ll[2, 3] = 5e4
    write_image(tmp_path / "sky.pfm", ll)
    assert main(["probe", "convert", str(tmp_path / "sky.pfm"), "--to", "cross-h", "--size", "4", "-o",
                 str(tmp_path / "cross.pfm")]) == 0
    cross = read_image(tmp_path / "cross.pfm")
    assert cross.shape == (12, 16, 3) and cross.max() > 1e3
