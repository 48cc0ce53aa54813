"""Exposure from EXIF time × aperture × ISO, and --ev-step for brackets without EXIF (#16 item 3)."""

from __future__ import annotations

import numpy as np
import pytest
from hdr_helpers import median_rel_error, scene
from PIL import Image, TiffImagePlugin

from relightviewer.cli import main
from relightviewer.errors import OptionError
from relightviewer.hdr.synthetic import make_stack
from relightviewer.hdr.times import ev_step_exposures, exif_exposures
from relightviewer.tasks.merge import MergeOptions, run_merge

# (time s, f-number, ISO) per frame; equivalent seconds at f/4 ISO 100 (the most common settings):
# 1/500, 1/125 (ISO 400), 1/32 (1/8 s at f/8), 1/8.  The times alone say 1/500, 1/500, 1/8, 1/8.
SETTINGS = [(1 / 500, 4.0, 100), (1 / 500, 4.0, 400), (1 / 8, 8.0, 100), (1 / 8, 4.0, 100)]
EQUIVALENT = [1 / 500, 1 / 125, 1 / 32, 1 / 8]


def _exif(t, n, iso, nested: bool) -> Image.Exif:
    """EXIF with ExposureTime (33434), FNumber (33437), ISOSpeedRatings (34855), in the EXIF IFD
    as cameras write it (``nested``) or in IFD0 (Pillow keeps only those in PNG and TIFF)."""
    exif = Image.Exif()
    ifd = exif.get_ifd(0x8769) if nested else exif
    ifd[33434] = TiffImagePlugin.IFDRational(*(1, round(1 / t)) if t < 1 else (round(t), 1))
    ifd[33437] = TiffImagePlugin.IFDRational(round(n * 10), 10)
    ifd[34855] = int(iso)
    return exif


@pytest.fixture(scope="module")
def truth():
    return make_stack(scene(48, 64, seed=3), EQUIVALENT, "gamma", seed=2)


def _write(folder, stack, ext, settings=SETTINGS):
    paths = []
    for k, (codes, s) in enumerate(zip(stack.codes, settings)):
        p = folder / f"frame{k}.{ext}"
        kw = {"quality": 95} if ext == "jpg" else {}
        if s is not None:
            kw["exif"] = _exif(*s, nested=ext == "jpg")
        Image.fromarray(codes).save(p, **kw)
        paths.append(p)
    return paths


def test_exif_exposures_units():
    t, note = exif_exposures("abcd", *zip(*SETTINGS))
    np.testing.assert_allclose(t, EQUIVALENT)
    assert "f/4" in note and "ISO 100" in note
    plain, note = exif_exposures("ab", [0.5, 0.25], [8.0, 8.0], [200, 200])  # constant: the times as they are
    assert plain.tolist() == [0.5, 0.25] and note == ""
    plain, _ = exif_exposures("ab", [0.5, 0.25], None, None)
    assert plain.tolist() == [0.5, 0.25]
    with pytest.raises(OptionError, match="b: no aperture in EXIF while the other images vary it"):
        exif_exposures("abc", [1, 1, 1], [2.0, None, 4.0], None)
    with pytest.raises(OptionError, match="no exposure time in EXIF"):
        exif_exposures("ab", [1, None], None, None)


# the noise floor of this 8-bit stack is ~3.1 % (the same merge with the true equivalent times)
@pytest.mark.parametrize("ext, tol", [("png", 0.04), ("tif", 0.04), ("jpg", 0.05)])
def test_varying_aperture_and_iso_merge_right(tmp_path, truth, ext, tol):
    paths = _write(tmp_path, truth, ext)
    result = run_merge(MergeOptions(paths))
    assert "exposures from EXIF time x aperture x ISO" in result.notes[0]
    np.testing.assert_allclose(result.merge.info["times"], EQUIVALENT, rtol=1e-3)
    err = median_rel_error(result.radiance, truth.radiance)
    assert err < tol, err
    if ext == "png":  # the same merge as with the true exposures; with the times alone it is wrong
        right = run_merge(MergeOptions(paths, times=tuple(EQUIVALENT)))
        np.testing.assert_allclose(result.radiance, right.radiance, rtol=1e-6)
        with pytest.warns(UserWarning, match="share the exposure time"):
            wrong = run_merge(MergeOptions(paths, times=tuple(s[0] for s in SETTINGS)))
        assert median_rel_error(wrong.radiance, truth.radiance) > 5 * err


def test_ev_step_orders_by_brightness(tmp_path, truth, capsys):
    paths = _write(tmp_path, truth, "png", [None] * 4)
    order = [2, 0, 3, 1]  # any file order
    shuffled = [str(paths[i]) for i in order]
    times, _ = ev_step_exposures([truth.codes[i] for i in order], 2.0)
    assert np.allclose(np.log2(times), [1, -3, 3, -1])  # 2 stops apart, the middle at 0
    out = tmp_path / "ev.hdr"
    assert main(["hdr", "merge", *shuffled, "--ev-step", "2", "-q", "-o", str(out)]) == 0
    assert "2 stops apart, ordered by brightness" in capsys.readouterr().out
    from relightviewer.imageio import read_image

    assert median_rel_error(read_image(out), truth.radiance) < 0.04
    # ... a 1-stop guess for the same 2-stop bracket is wrong
    assert main(["hdr", "merge", *shuffled, "--ev-step", "1", "-q", "-o", str(tmp_path / "ev1.hdr")]) == 0
    assert median_rel_error(read_image(tmp_path / "ev1.hdr"), truth.radiance) > 0.1


def _error_line(capsys) -> str:
    err = [e for e in capsys.readouterr().err.strip().splitlines() if "error:" in e]
    assert len(err) == 1 and err[0].startswith("relightviewer hdr: error:"), err
    return err[0]


def test_no_exposures_error_names_both_ways(tmp_path, truth, capsys):
    paths = [str(p) for p in _write(tmp_path, truth, "png", [None] * 4)]
    assert main(["hdr", "merge", *paths, "-q", "-o", str(tmp_path / "x.hdr")]) == 2
    line = _error_line(capsys)
    assert "no exposure time in EXIF" in line and "--times" in line and "--ev-step" in line, line
    assert main(["hdr", "merge", *paths, "--ev-step", "0", "-q", "-o", str(tmp_path / "x.hdr")]) == 2
    assert "--ev-step 0" in _error_line(capsys)
    (tmp_path / "t.txt").write_text("".join(f"frame{k}.png {t}\n" for k, t in enumerate(EQUIVALENT)))
    assert main(["hdr", "merge", *paths, "--ev-step", "1", "--times", str(tmp_path / "t.txt"), "-q", "-o",
                 str(tmp_path / "x.hdr")]) == 2
    assert "--ev-step and --times both give the exposures" in _error_line(capsys)
    assert not (tmp_path / "x.hdr").exists()
