"""RAW and DNG brackets through rawpy (LibRaw): linear data, no response recovery (#16 item 3).

There is no camera RAW file in shared/data, so the tests write tiny DNGs themselves
(:mod:`relightviewer.hdr.dng`: a TIFF with the DNG tags, an RGGB colour-filter array of 16-bit
samples and an EXIF IFD, which LibRaw reads like a camera's).  Its colour matrix makes camera RGB
linear sRGB, so the merged radiance can be compared with the radiance the mosaic was made from.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
from hdr_helpers import median_rel_error, scene

from relightviewer.cli import main
from relightviewer.errors import FormatError, InputError
from relightviewer.hdr import dng
from relightviewer.imageio import read_image

rawpy = pytest.importorskip("rawpy")

BLACK, WHITE = 512, 15000  # a 14-bit sensor with a black offset
AS_SHOT = (0.5, 1.0, 0.8)  # AsShotNeutral: camera multipliers 2, 1, 1.25
# (seconds, f-number, ISO): equivalent exposures 1/2000, 1/125 (1/500 s at ISO 400), 1/8 (1/2 s at f/8)
SETTINGS = [(1 / 2000, 4.0, 100), (1 / 500, 4.0, 400), (1 / 2, 8.0, 100)]
EQUIVALENT = np.array([1 / 2000, 1 / 125, 1 / 8])


def write_dng(path, cfa, exposure_time, f_number, iso, neutral=AS_SHOT):
    return dng.write_dng(path, cfa, exposure_time, f_number, iso, neutral=neutral, black=BLACK, white=WHITE)


def _mosaic(exposed):
    return dng.mosaic(exposed, BLACK, WHITE)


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


def test_the_library_merges_raw_paths_as_the_command_does(bracket):
    """hdr.merge_exposures on .dng paths: linear (no response recovered), the camera's white
    balance and colour matrix applied — the same radiance as `hdr merge` writes."""
    from relightviewer.hdr import merge_exposures

    folder, paths, radiance = bracket
    result = merge_exposures(paths)  # exposures from the EXIF, as shot
    assert result.response.info.get("linear") is True  # no response was recovered
    assert "raw" in result.info and result.info["raw"]["wb_gains"] == pytest.approx([2.0, 1.0, 1.25], rel=0.01)
    assert main(["hdr", "merge", *map(str, paths), "-q", "-o", str(folder / "cli.exr")]) == 0
    np.testing.assert_allclose(result.radiance, read_image(folder / "cli.exr"), rtol=2e-3)
    with pytest.raises(InputError, match="RAW"):
        merge_exposures(paths, response=result.response)
