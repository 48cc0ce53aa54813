"""OpenEXR and LDR I/O, atomic writes, input protection, format sniffing."""

from __future__ import annotations

import os

import numpy as np
import pytest

from relightviewer.errors import FormatError, InputError, OutputError
from relightviewer.imageio import (
    check_outputs,
    read_exr,
    read_image,
    read_image_info,
    read_ldr,
    write_exr,
    write_image,
    write_ldr,
)


def test_exr_float32_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(1)
    img = np.exp(rng.normal(0, 4, (9, 13, 3))).astype(np.float32)
    img[0, 0] = 1e6
    write_image(tmp_path / "a.exr", img)
    back, info = read_image_info(tmp_path / "a.exr")
    np.testing.assert_array_equal(back, img)
    assert info["format"] == "exr" and info["envmap"] is None
    assert set(info["channels"].values()) == {"float32"}


def test_exr_half_round_trip_and_overflow_warning(tmp_path):
    img = np.full((4, 4, 3), 0.3, np.float32)
    write_exr(tmp_path / "h.exr", img, half=True)
    back, info = read_exr(tmp_path / "h.exr")
    assert back.dtype == np.float32 and set(info["channels"].values()) == {"float16"}
    np.testing.assert_allclose(back, img, rtol=1e-3)
    img[0, 0] = 1e5
    with pytest.warns(UserWarning, match="65504"):
        write_exr(tmp_path / "h2.exr", img, half=True)


def test_exr_rgba_and_envmap_attribute(tmp_path):
    img = np.random.default_rng(2).random((8, 16, 4)).astype(np.float32)
    write_exr(tmp_path / "env.exr", img, envmap="latlong")
    rgb, info = read_exr(tmp_path / "env.exr")
    rgba, _ = read_exr(tmp_path / "env.exr", with_alpha=True)
    assert rgb.shape == (8, 16, 3) and rgba.shape == (8, 16, 4)
    np.testing.assert_array_equal(rgba, img)
    assert info["envmap"] == "latlong" and info["has_alpha"]


def test_shared_cubemaps_decode_with_envmap(shared_data):
    for name, env in [("KernerEnvCube.exr", "cube"), ("KernerEnvLatLong.exr", "latlong")]:
        img, info = read_image_info(shared_data / "cubemaps" / name)
        assert info["envmap"] == env
        assert np.all(np.isfinite(img)) and img.max() > 1


def test_corrupt_exr_is_a_format_error(tmp_path):
    p = tmp_path / "bad.exr"
    p.write_bytes(b"\x76\x2f\x31\x01" + bytes(100))
    with pytest.raises(FormatError, match="bad.exr"):
        read_image(p)


def test_ldr_8bit_png_codes_and_scaling(tmp_path):
    codes = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 14
    write_ldr(tmp_path / "a.png", codes)
    ldr = read_ldr(tmp_path / "a.png")
    np.testing.assert_array_equal(ldr.codes, codes)
    assert ldr.bit_depth == 8
    np.testing.assert_allclose(ldr.image, codes / 255.0, rtol=1e-6)


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_ldr_16bit_colour_keeps_all_bits(tmp_path, suffix):
    codes = (np.random.default_rng(3).random((5, 7, 3)) * 65535).astype(np.uint16)
    write_ldr(tmp_path / f"a{suffix}", codes)
    ldr = read_ldr(tmp_path / f"a{suffix}")
    assert ldr.bit_depth == 16
    np.testing.assert_array_equal(ldr.codes, codes)
    np.testing.assert_allclose(ldr.image, codes / 65535.0, rtol=1e-6)


def test_ldr_16bit_grey_png(tmp_path):
    from PIL import Image

    g = (np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000).astype(np.uint16)
    Image.fromarray(g).save(tmp_path / "g.png")
    ldr = read_ldr(tmp_path / "g.png")
    assert ldr.bit_depth == 16 and ldr.codes.shape == (3, 4, 3)
    np.testing.assert_array_equal(ldr.codes[..., 1], g)


def test_jpeg_exif_exposure_time_aperture_iso(tmp_path):
    from PIL import Image

    im = Image.fromarray(np.full((8, 8, 3), 100, np.uint8))
    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769)
    ifd[33434] = 1 / 250  # ExposureTime
    ifd[33437] = 8.0  # FNumber
    ifd[34855] = 200  # ISO
    im.save(tmp_path / "e.jpg", exif=exif)
    ldr = read_ldr(tmp_path / "e.jpg")
    assert ldr.exposure_time == pytest.approx(1 / 250)
    assert ldr.f_number == pytest.approx(8.0) and ldr.iso == pytest.approx(200)


def test_shutter_speed_value_fallback(tmp_path):
    from PIL import Image

    im = Image.fromarray(np.full((8, 8, 3), 100, np.uint8))
    exif = Image.Exif()
    exif.get_ifd(0x8769)[37377] = 5.0  # APEX: t = 2**-5
    im.save(tmp_path / "s.jpg", exif=exif)
    assert read_ldr(tmp_path / "s.jpg").exposure_time == pytest.approx(1 / 32)


def test_float_ldr_write_clips_and_refuses_nan(tmp_path):
    write_image(tmp_path / "c.png", np.array([[[-1.0, 0.5, 2.0]]], np.float32))
    np.testing.assert_array_equal(read_ldr(tmp_path / "c.png").codes, [[[0, 128, 255]]])
    with pytest.raises(InputError):
        write_image(tmp_path / "n.png", np.full((1, 1, 3), np.nan, np.float32))
    assert not (tmp_path / "n.png").exists()


def test_missing_and_garbage_files(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_image(tmp_path / "missing.hdr")
    (tmp_path / "junk.png").write_bytes(b"this is not an image at all")
    with pytest.raises(FormatError, match="junk.png"):
        read_image(tmp_path / "junk.png")
    with pytest.raises(InputError, match="folder"):
        read_image(tmp_path)


def test_unknown_output_suffix(tmp_path):
    with pytest.raises(InputError, match=".xyz"):
        write_image(tmp_path / "a.xyz", np.zeros((2, 2, 3), np.float32))


def test_failed_write_keeps_the_old_file_and_leaves_no_temp(tmp_path):
    target = tmp_path / "keep.hdr"
    write_image(target, np.ones((4, 8, 3), np.float32))
    before = target.read_bytes()
    with pytest.raises(InputError):
        write_image(target, np.full((4, 8, 3), np.inf, np.float32))
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["keep.hdr"]


def test_output_folder_missing(tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        write_image(tmp_path / "nope" / "a.hdr", np.ones((2, 2, 3), np.float32))


def test_check_outputs_refuses_overwriting_an_input(tmp_path):
    a = tmp_path / "a.hdr"
    a.write_bytes(b"x")
    os.symlink(a, tmp_path / "link.hdr")
    check_outputs([tmp_path / "b.hdr"], [a])
    with pytest.raises(OutputError, match="overwrite"):
        check_outputs([tmp_path / "link.hdr"], [a])


def test_non_finite_exr_input_is_refused(tmp_path):
    img = np.ones((2, 2, 3), np.float32)
    img[0, 0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):  # never written by the project ...
        write_exr(tmp_path / "nan.exr", img)
    assert not (tmp_path / "nan.exr").exists()
    import OpenEXR  # ... but read from other tools

    OpenEXR.File({"type": OpenEXR.scanlineimage}, {"RGB": img}).write(str(tmp_path / "nan.exr"))
    with pytest.raises(FormatError, match="NaN"):
        read_image(tmp_path / "nan.exr")


def test_written_files_respect_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        write_image(tmp_path / "p.hdr", np.ones((2, 8, 3), np.float32))
    finally:
        os.umask(old)
    assert (tmp_path / "p.hdr").stat().st_mode & 0o777 == 0o644


def test_garbage_with_an_hdr_suffix_gets_the_radiance_reader_message(tmp_path):
    (tmp_path / "junk.hdr").write_bytes(b"junk\n")
    with pytest.raises(FormatError, match="junk.hdr: not a Radiance HDR file"):
        read_image(tmp_path / "junk.hdr")
    (tmp_path / "junk.exr").write_bytes(b"junk\n")
    with pytest.raises(FormatError, match="junk.exr: not a readable OpenEXR file"):
        read_image(tmp_path / "junk.exr")


def test_an_exr_named_hdr_is_read_by_its_content(tmp_path):
    img = np.full((2, 4, 3), 0.25, np.float32)
    write_image(tmp_path / "a.exr", img)
    (tmp_path / "a.exr").rename(tmp_path / "really_exr.hdr")
    np.testing.assert_array_equal(read_image(tmp_path / "really_exr.hdr"), img)
