"""RAW and DNG brackets through rawpy (LibRaw): linear data, no response recovery (#16 item 3).

There is no camera RAW file in shared/data, so the tests write tiny DNGs themselves: a TIFF with
the DNG tags, an RGGB colour-filter array of 16-bit samples and an EXIF IFD, which LibRaw reads
like a camera's.  Its ColorMatrix1 is XYZ -> linear sRGB, so camera RGB *is* linear sRGB and the
merged radiance can be compared with the radiance the mosaic was made from.
"""

from __future__ import annotations

import struct
import sys
from fractions import Fraction

import numpy as np
import pytest
from hdr_helpers import median_rel_error, scene

from relightviewer.cli import main
from relightviewer.errors import FormatError, InputError
from relightviewer.imageio import read_image

rawpy = pytest.importorskip("rawpy")

XYZ_TO_SRGB = np.array([[3.2404542, -1.5371385, -0.4985314], [-0.9692660, 1.8760108, 0.0415560],
                        [0.0556434, -0.2040259, 1.0572252]])
_FMT = {1: "B", 2: "B", 3: "H", 4: "I", 5: "II", 10: "ii"}  # TIFF types: byte ascii short long (s)rational
BLACK, WHITE = 512, 15000  # a 14-bit sensor with a black offset
AS_SHOT = (0.5, 1.0, 0.8)  # AsShotNeutral: camera multipliers 2, 1, 1.25
# (seconds, f-number, ISO): equivalent exposures 1/2000, 1/125 (1/500 s at ISO 400), 1/8 (1/2 s at f/8)
SETTINGS = [(1 / 2000, 4.0, 100), (1 / 500, 4.0, 400), (1 / 2, 8.0, 100)]
EQUIVALENT = np.array([1 / 2000, 1 / 125, 1 / 8])


def _rat(v):
    f = Fraction(float(v)).limit_denominator(1 << 20)
    return (f.numerator, f.denominator)


def _ifd(entries, offset):
    """One little-endian IFD placed at ``offset``, its long values right after it."""
    entries = sorted(entries)
    extra_at = offset + 2 + 12 * len(entries) + 4
    head, extra = struct.pack("<H", len(entries)), b""
    for tag, typ, vals in entries:
        raw = b"".join(struct.pack("<" + _FMT[typ], *(v if isinstance(v, tuple) else (v,))) for v in vals)
        if len(raw) <= 4:
            head += struct.pack("<HHI", tag, typ, len(vals)) + raw.ljust(4, b"\0")
        else:
            head += struct.pack("<HHII", tag, typ, len(vals), extra_at + len(extra))
            extra += raw + b"\0" * (len(raw) & 1)
    return head + struct.pack("<I", 0) + extra


def write_dng(path, cfa, exposure_time, f_number, iso, neutral=AS_SHOT):
    """A minimal uncompressed DNG 1.4 of an RGGB mosaic ``cfa`` (H, W) uint16."""
    h, w = cfa.shape
    data = np.ascontiguousarray(cfa, dtype="<u2").tobytes()
    exif_at = 8 + len(data)
    exif = _ifd([(33434, 5, [_rat(exposure_time)]), (33437, 5, [_rat(f_number)]), (34855, 3, [int(iso)])],
                exif_at)
    ifd0_at = exif_at + len(exif)

    def text(s):
        return list(s.encode() + b"\0")

    ifd0 = _ifd([
        (254, 4, [0]), (256, 4, [w]), (257, 4, [h]), (258, 3, [16]), (259, 3, [1]), (262, 3, [32803]),
        (271, 2, text("Relightviewer")), (272, 2, text("Test")), (273, 4, [8]), (274, 3, [1]), (277, 3, [1]),
        (278, 4, [h]), (279, 4, [len(data)]), (284, 3, [1]), (33421, 3, [2, 2]), (33422, 1, [0, 1, 1, 2]),
        (34665, 4, [exif_at]), (50706, 1, [1, 4, 0, 0]), (50707, 1, [1, 1, 0, 0]),
        (50708, 2, text("Relightviewer Test")), (50714, 4, [BLACK]), (50717, 4, [WHITE]),
        (50721, 10, [_rat(v) for v in XYZ_TO_SRGB.ravel()]), (50728, 5, [_rat(v) for v in neutral]),
        (50778, 3, [21]),
    ], ifd0_at)
    path.write_bytes(b"II*\0" + struct.pack("<I", ifd0_at) + data + exif + ifd0)
    return path


def _mosaic(exposed):
    """Sensor samples of an (H, W, 3) exposure (1 = white): RGGB, clipped at the white level."""
    v = BLACK + np.clip(exposed, 0.0, 1.0) * (WHITE - BLACK)
    cfa = v[..., 1].copy()
    cfa[0::2, 0::2] = v[0::2, 0::2, 0]
    cfa[1::2, 1::2] = v[1::2, 1::2, 2]
    return np.round(cfa).astype(np.uint16)


@pytest.fixture(scope="module")
def bracket(tmp_path_factory):
    folder = tmp_path_factory.mktemp("raw")
    radiance = scene(48, 64, seed=5, dynamic_range=3e3)
    radiance *= 1.0 / np.percentile(radiance, 99.5)  # x 2000 s^-1: 0.5 % clip even in the shortest exposure
    paths = [write_dng(folder / f"IMG_{k}.dng", _mosaic(radiance * 2000 * e), *s)
             for k, (e, s) in enumerate(zip(EQUIVALENT, SETTINGS))]
    return folder, paths, radiance


def test_read_raw_is_linear_with_its_exif(bracket):
    from relightviewer.hdr.raw import read_raw

    _, paths, radiance = bracket
    im = read_raw(paths[1])
    assert im.codes.dtype == np.uint16 and im.codes.shape == (48, 64, 3) and im.bit_depth == 16
    assert (im.exposure_time, im.f_number, im.iso) == pytest.approx((1 / 500, 4.0, 400), rel=1e-6)
    np.testing.assert_allclose(im.wb_gains, [2.0, 1.0, 1.25], rtol=1e-4)
    expect = np.clip(radiance * 2000 * EQUIVALENT[1], 0, 1) * 65535
    ok = (expect > 300) & (expect < 60000)
    ratio = im.codes[ok] / expect[ok]
    assert abs(np.median(ratio) - 1) < 0.01 and np.percentile(np.abs(ratio - 1), 75) < 0.03  # linear, gain 1
    assert read_raw(paths[1], "none").wb_gains.tolist() == [1.0, 1.0, 1.0]


def test_a_bright_exposure_keeps_its_scale(tmp_path):
    """LibRaw's default adjust_maximum_thr (0.75) rescales a frame whose peak is above 0.75 x white
    (here by 11 %); every frame of a bracket must keep the same scale."""
    from relightviewer.hdr.raw import read_raw

    radiance = scene(48, 64, seed=1)
    radiance *= 0.9 / radiance.max()
    codes = read_raw(write_dng(tmp_path / "bright.dng", _mosaic(radiance), *SETTINGS[0])).codes
    assert np.median(codes / (radiance * 65535)) == pytest.approx(1.0, abs=0.005)


def test_merge_raw_bracket(bracket, capsys):
    folder, paths, radiance = bracket
    out = folder / "none.exr"
    assert main(["hdr", "merge", *map(str, paths), "--raw-wb", "none", "-q", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "no response recovery needed" in text and "white balance none" in text, text
    assert "exposures from EXIF time x aperture x ISO" in text and "curve" not in text
    merged = read_image(out)
    assert median_rel_error(merged, radiance) < 0.002  # demosaicing only (0.04 %); with the times alone 81 %
    # the longest exposure clips three quarters of the frame: there the merge follows the others
    clipped = (radiance * 2000 * EQUIVALENT[2] > 1).all(axis=2)
    assert clipped.mean() > 0.5
    ratio = merged / radiance
    assert np.median(ratio[clipped]) / np.median(ratio[~clipped]) == pytest.approx(1.0, abs=0.002)
    # as shot: the camera's multipliers on top, one ratio per channel
    assert main(["hdr", "merge", *map(str, paths), "-q", "-o", str(folder / "shot.exr")]) == 0
    assert "white balance as-shot" in capsys.readouterr().out
    gains = np.median((read_image(folder / "shot.exr") / merged).reshape(-1, 3), axis=0)
    np.testing.assert_allclose(gains, [2.0, 1.0, 1.25], rtol=0.01)


def _error_line(capsys) -> str:
    err = [e for e in capsys.readouterr().err.strip().splitlines() if "error:" in e]
    assert len(err) == 1 and err[0].startswith("relightviewer hdr: error:"), err
    return err[0]


def test_tiff_container_raw_is_not_read_as_its_preview(tmp_path, capsys):
    """A .nef whose first page is an 8-bit preview (what Pillow would read) is refused, not merged."""
    from PIL import Image

    from relightviewer.imageio import read_ldr

    fakes = []
    for k in range(2):
        fakes.append(tmp_path / f"DSC_{k}.nef")
        Image.fromarray(np.full((120, 160, 3), 60 * (k + 1), np.uint8)).save(fakes[-1], format="TIFF")
    with pytest.raises(FormatError, match="camera RAW file"):
        read_ldr(fakes[0])
    from PIL import TiffImagePlugin

    tags = TiffImagePlugin.ImageFileDirectory_v2()
    tags[50706], tags.tagtype[50706] = bytes((1, 4, 0, 0)), 1  # DNGVersion: a DNG's RGB preview page, named .tif
    Image.fromarray(np.zeros((120, 160, 3), np.uint8)).save(tmp_path / "dng.tif", tiffinfo=tags)
    with pytest.raises(FormatError, match="a DNG camera RAW file; rename it .dng"):
        read_ldr(tmp_path / "dng.tif")
    assert main(["hdr", "merge", *map(str, fakes), "--times", str(tmp_path / "nope.txt"), "-q", "-o",
                 str(tmp_path / "x.hdr")]) == 2
    capsys.readouterr()
    assert main(["hdr", "merge", *map(str, fakes), "-q", "-o", str(tmp_path / "x.hdr")]) == 2
    line = _error_line(capsys)
    assert "DSC_0.nef: not a RAW file LibRaw can read" in line, line
    assert not (tmp_path / "x.hdr").exists()


def test_raw_option_mistakes(bracket, tmp_path, capsys):
    folder, paths, _ = bracket
    png = tmp_path / "a.png"
    from PIL import Image

    Image.fromarray(np.zeros((48, 64, 3), np.uint8)).save(png)
    cases = [
        (["merge", str(paths[0]), str(png)], "is a camera RAW file but"),
        (["response", *map(str, paths), "-o", str(tmp_path / "c.csv")], "no response curve to recover"),
        (["merge", *map(str, paths), "--save-response", str(tmp_path / "c.csv")], "--save-response: "),
    ]
    for args, text in cases:
        out = [] if "-o" in args else ["-o", str(tmp_path / "x.hdr")]
        assert main(["hdr", *args, *out, "-q"]) == 2
        assert text in _error_line(capsys)


def test_without_rawpy_one_line_names_the_install(bracket, monkeypatch):
    from relightviewer.hdr.raw import read_raw

    monkeypatch.setitem(sys.modules, "rawpy", None)
    with pytest.raises(InputError, match="pip install rawpy"):
        read_raw(bracket[1][0])
