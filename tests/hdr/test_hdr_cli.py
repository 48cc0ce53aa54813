"""``relightviewer hdr response|merge`` through relightviewer.cli.main: outputs and one-line errors."""

from __future__ import annotations

import numpy as np
import pytest
from hdr_helpers import scene

from relightviewer.cli import main
from relightviewer.hdr import load_response_csv
from relightviewer.hdr.synthetic import make_stack, write_stack
from relightviewer.imageio import read_image, write_image


@pytest.fixture()
def bracket(tmp_path):
    st = make_stack(scene(32, 48), [1 / 500, 1 / 125, 1 / 30, 1 / 8, 1 / 2], "gamma", seed=1)
    paths = write_stack(tmp_path, st)
    return tmp_path, [str(p) for p in paths], str(tmp_path / "image_list.txt")


def _one_line_error(capsys, text):
    err = capsys.readouterr().err.strip().splitlines()
    errors = [e for e in err if "error:" in e]
    assert len(errors) == 1 and errors[0].startswith("relightviewer hdr: error:"), err
    assert text in errors[0], errors[0]


def test_response_and_merge(bracket, capsys):
    folder, paths, times = bracket
    csv, png = folder / "curve.csv", folder / "curve.png"
    assert main(["hdr", "response", *paths, "--times", times, "-o", str(csv), "--plot", str(png), "-q"]) == 0
    out = capsys.readouterr().out
    assert "monotone" in out and csv.is_file() and png.is_file()
    assert load_response_csv(csv).monotonicity().is_monotone
    hdr = folder / "out.hdr"
    assert main(["hdr", "merge", *paths, "--times", times, "-o", str(hdr), "-q", "--save-response",
                 str(folder / "c2.csv")]) == 0
    assert "saturated" in capsys.readouterr().out
    rad = read_image(hdr)
    assert rad.shape == (32, 48, 3) and np.all(np.isfinite(rad)) and np.all(rad > 0)
    exr = folder / "out.exr"
    assert main(["hdr", "merge", *paths, "--times", times, "--response", str(csv), "-o", str(exr), "-q",
                 "--align", "--exclude-color", "0,0,255", "--grey-patch", "0,0,8,8"]) == 0
    assert np.all(np.isfinite(read_image(exr)))
    assert main(["hdr", "merge", *paths, "--times", times, "--method", "robertson2003", "-o",
                 str(folder / "rob.hdr"), "-q"]) == 0


def test_progress_is_printed(bracket, capsys):
    folder, paths, times = bracket
    assert main(["hdr", "merge", *paths, "--times", times, "-o", str(folder / "p.hdr")]) == 0
    err = capsys.readouterr().err
    assert "hdr merge:" in err and "100.0%" in err


def test_no_verb_prints_help(capsys):
    assert main(["hdr"]) == 0
    assert "response" in capsys.readouterr().out


def test_wrong_order_warns_but_works(bracket, capsys):
    folder, paths, _ = bracket
    lst = folder / "reversed.txt"
    lst.write_text("\n".join(f"exposure_{k:02d}.png {t}" for k, t in enumerate([0.5, 1 / 8, 1 / 30, 1 / 125, 1 / 500])))
    assert main(["hdr", "merge", *paths, "--times", str(lst), "-o", str(folder / "w.hdr"), "-q"]) == 0
    assert "warning:" in capsys.readouterr().err


def _bad_cases(folder, paths, times):
    small = folder / "small.png"
    write_image(small, np.zeros((8, 8, 3), np.uint8))
    corrupt = folder / "corrupt.png"
    corrupt.write_bytes(b"\x89PNG\r\n\x1a\n not really")
    unlisted = folder / "unlisted.txt"
    unlisted.write_text("exposure_00.png 1/500\n")
    mask = folder / "mask.png"
    write_image(mask, np.zeros((5, 5, 3), np.uint8))
    badcsv = folder / "bad.csv"
    badcsv.write_text("z,g\n1,2\n")
    t_csv = folder / "times.csv"
    t_csv.write_text(open(times).read())
    with_small = folder / "with_small.txt"
    with_small.write_text(open(times).read() + "small.png 1\n")
    o = str(folder / "o.hdr")
    return [
        (["merge", paths[0], "--times", times, "-o", o], "at least two exposures"),
        (["merge", paths[0], str(small), "--times", str(with_small), "-o", o], "size 8x8 differs"),
        (["merge", *paths, "--times", str(folder / "nope.txt"), "-o", o], "no such exposure list file"),
        (["merge", *paths, "--times", str(unlisted), "-o", o], "not listed"),
        (["merge", *paths, "-o", o], "no exposure time in EXIF"),
        (["merge", *paths, "--times", times, "--exclude-color", "1,2", "-o", o], "--exclude-color needs 3"),
        (["merge", *paths, "--times", times, "--grey-patch", "a,b,c,d", "-o", o], "--grey-patch needs 4"),
        (["merge", *paths, "--times", times, "-o", str(folder / "o.png")], "write the radiance map as .hdr or .exr"),
        (["merge", *paths, str(corrupt), "--times", times, "-o", o], "corrupt.png"),
        (["merge", *paths, "--times", times, "--mask", str(mask), "-o", o], "mask is 5x5"),
        (["merge", *paths, "--times", times, "--response", str(badcsv), "-o", o], "expected the header"),
        (["merge", *paths, "--times", times, "--grey-patch", "500,500,600,600", "-o", o], "grey"),
        (["response", *paths, "--times", str(t_csv), "-o", str(t_csv)], "refusing to overwrite"),
        (["response", *paths, "--times", times, "-o", str(folder / "c.txt")], "written as .csv"),
        (["response", *paths, "--times", times, "--samples", "3", "-o", str(folder / "c.csv")], "--samples"),
    ]


def test_bad_input_exits_2_with_one_line(bracket, capsys):
    folder, paths, times = bracket
    for args, text in _bad_cases(folder, paths, times):
        capsys.readouterr()
        assert main(["hdr", *args, "-q"]) == 2, args
        _one_line_error(capsys, text)


def test_times_from_exif(tmp_path, capsys):
    from PIL import Image, TiffImagePlugin

    st = make_stack(scene(32, 48), [1 / 500, 1 / 125, 1 / 30, 1 / 8], "gamma", seed=1)
    paths = []
    for k, (codes, t) in enumerate(zip(st.codes, st.times)):
        exif = Image.Exif()
        exif[33434] = TiffImagePlugin.IFDRational(1, round(1 / t))  # ExposureTime
        p = tmp_path / f"e{k}.png"
        Image.fromarray(codes).save(p, exif=exif.tobytes())
        paths.append(str(p))
    out = tmp_path / "exif.hdr"
    assert main(["hdr", "merge", *paths, "-o", str(out), "-q"]) == 0
    rad = read_image(out)
    assert np.all(np.isfinite(rad)) and np.all(rad > 0)
    # the same merge with the times given explicitly is identical
    lst = tmp_path / "l.txt"
    lst.write_text("".join(f"e{k}.png 1/{round(1 / t)}\n" for k, t in enumerate(st.times)))
    out2 = tmp_path / "list.hdr"
    assert main(["hdr", "merge", *paths, "--times", str(lst), "-o", str(out2), "-q"]) == 0
    assert np.array_equal(read_image(out2), rad)


def test_sixteen_bit_files(tmp_path, capsys):
    st = make_stack(scene(32, 48), [1 / 500, 1 / 60, 1 / 8, 1], "gamma", bit_depth=16, seed=1)
    paths = [str(p) for p in write_stack(tmp_path, st)]
    lst = str(tmp_path / "image_list.txt")
    csv = tmp_path / "c16.csv"
    assert main(["hdr", "response", *paths, "--times", lst, "--bins", "512", "-o", str(csv), "-q"]) == 0
    curve = load_response_csv(csv)
    assert curve.bit_depth == 16 and curve.n_codes == 512
    out = tmp_path / "o16.exr"
    assert main(["hdr", "merge", *paths, "--times", lst, "--response", str(csv), "-o", str(out), "-q"]) == 0
    rad = read_image(out)
    assert np.all(np.isfinite(rad)) and np.all(rad > 0)
    assert main(["hdr", "merge", *paths, "--times", lst, "--bins", "300", "-o", str(out), "-q"]) == 2
    _one_line_error(capsys, "power of two")


def _files(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize("verb, extra", [
    ("response", ["-o", "{d}/c.csv", "--plot", "{d}/nodir/p.png"]),
    ("merge", ["-o", "{d}/r.hdr", "--save-response", "{d}/nodir/c.csv"]),
    ("merge", ["-o", "{d}/nodir/r.hdr", "--save-response", "{d}/c.csv"]),
])
def test_every_output_is_checked_before_any_work(bracket, capsys, verb, extra):
    """A bad second output stops the command before it reads anything: one line, no progress, no file."""
    folder, paths, times = bracket
    before = _files(folder)
    argv = ["hdr", verb, *paths, "--times", times, *(a.replace("{d}", str(folder)) for a in extra)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not exist" in err[0], err
    assert _files(folder) == before


def test_output_in_a_read_only_folder_is_refused_first(bracket, capsys, tmp_path):
    import os

    folder, paths, times = bracket
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        assert main(["hdr", "merge", *paths, "--times", times, "-o", str(ro / "r.hdr")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "not writable" in err[0], err
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize("bad", ["1e-320", "1e-12", "1e9"])
def test_unusable_exposure_time_is_refused_before_reading(bracket, capsys, bad):
    """1e-320 s would make the radiance infinite (1/t overflows): refused with the line, nothing read."""
    folder, paths, _ = bracket
    names = [p.split("/")[-1] for p in paths]
    lst = folder / "bad_times.txt"
    lst.write_text("".join(f"{n} {bad if k == 0 else 2.0 ** -k}\n" for k, n in enumerate(names)))
    before = _files(folder)
    assert main(["hdr", "merge", *paths, "--times", str(lst), "-o", str(folder / "r.hdr")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "line 1" in err[0] and "outside the usable" in err[0], err
    assert _files(folder) == before


def test_unusable_exposure_time_in_options_and_library(bracket):
    from relightviewer.errors import InputError, OptionError
    from relightviewer.hdr import as_stack
    from relightviewer.tasks.merge import MergeOptions

    folder, paths, _ = bracket
    with pytest.raises(OptionError, match="outside the usable"):
        MergeOptions(images=paths, times=(1e-320, 0.1, 0.2, 0.3, 0.4))
    codes = [read_image(p) for p in paths[:2]]
    codes = [np.clip(np.rint(c * 255), 0, 255).astype(np.uint8) for c in codes]
    with pytest.raises(InputError, match="outside the usable"):
        as_stack(codes, [1e-320, 1.0])


def test_given_curve_merges_a_stack_clipped_in_every_exposure(tmp_path, capsys):
    """Every pixel white or black in every exposure: with --response and the default (noise) weights
    the merge has no samples to estimate from, keeps the hat weights and merges (issue 16 part 3)."""
    from relightviewer.hdr import save_response_csv
    from relightviewer.hdr.synthetic import true_response

    codes = np.zeros((16, 24, 3), dtype=np.uint8)
    codes[:, 12:] = 255
    paths = []
    for k in range(3):
        p = tmp_path / f"e{k}.png"
        write_image(p, codes, bit_depth=8)
        paths.append(str(p))
    (tmp_path / "t.txt").write_text("e0.png 1/100\ne1.png 1/25\ne2.png 1/6\n")
    curve = tmp_path / "curve.csv"
    save_response_csv(curve, true_response("gamma", 8))
    out = tmp_path / "r.hdr"
    for weights in ([], ["--weights", "hat"]):
        assert main(["hdr", "merge", *paths, "--times", str(tmp_path / "t.txt"), "--response", str(curve),
                     "-o", str(out), "-q", *weights]) == 0, capsys.readouterr().err
        text = capsys.readouterr().out
        assert "192 pixel(s) (50.00%) saturated and 192 (50.00%) black" in text, text
        rad = read_image(out)
        assert np.all(np.isfinite(rad)) and np.all(rad > 0)
        assert rad[:, 12:].min() > rad[:, :12].max()
    # recovering a curve from such a stack is still impossible, and says why
    assert main(["hdr", "merge", *paths, "--times", str(tmp_path / "t.txt"), "-o", str(tmp_path / "x.hdr")]) == 2
    assert "every pixel is clipped" in capsys.readouterr().err
