"""HDR support pieces: exposure list files, response CSV and plot, MTB alignment, the taipei stack."""

from __future__ import annotations

import numpy as np
import pytest
from hdr_helpers import scene
from scipy.stats import spearmanr

from relightviewer.errors import FormatError, InputError
from relightviewer.hdr import (
    ResponseCurve,
    as_stack,
    load_response_csv,
    merge_exposures,
    plot_response,
    read_exposure_list,
    recover_response,
    save_response_csv,
    times_for_files,
)
from relightviewer.hdr.align_mtb import apply_shifts, mtb_shifts
from relightviewer.hdr.synthetic import bracket_times, make_stack, true_response, write_stack
from relightviewer.hdr.times import parse_time
from relightviewer.imageio import read_ldr


def test_parse_time():
    assert parse_time("1/250") == pytest.approx(0.004)
    assert parse_time("1/8000") == pytest.approx(1 / 8000)
    assert parse_time("30") == 30.0
    assert parse_time("0.5s") == 0.5
    with pytest.raises(ValueError):
        parse_time("fast")


def test_list_file_formats(tmp_path):
    p = tmp_path / "list.txt"
    p.write_text("# Filename exposure 1/shutter\n\na.png 1/250 250 extra cols\nb.png 30   # a comment\n c.jpg 0.5\n")
    assert read_exposure_list(p) == {"a.png": pytest.approx(0.004), "b.png": 30.0, "c.jpg": 0.5}
    # Debevec's HDRShop lists give 1/shutter_speed in the second column
    q = tmp_path / "memorial.hdr_image_list.txt"
    q.write_text("# Filename  1/shutter_speed f/stop gain(db) ND_filters\nmemorial0061.ppm 0.03125 8 0 0\n"
                 "memorial0062.ppm 0.0625 8 0 0\n")
    assert read_exposure_list(q) == {"memorial0061.ppm": 32.0, "memorial0062.ppm": 16.0}


@pytest.mark.parametrize(
    "text, match",
    [
        ("a.png\n", "line 1: expected 'name seconds'"),
        ("a.png 1/0\n", "line 1: '1/0' is not an exposure time"),
        ("a.png -2\n", "line 1: exposure time must be positive"),
        ("a.png 1\nb.png 2\na.png 3\n", "line 3: a.png is listed twice"),
        ("# only comments\n", "no 'name seconds' lines"),
    ],
)
def test_list_file_errors_name_file_and_line(tmp_path, text, match):
    p = tmp_path / "bad.txt"
    p.write_text(text)
    with pytest.raises(FormatError, match=match) as exc:
        read_exposure_list(p)
    assert "bad.txt" in str(exc.value)


def test_times_for_files(tmp_path):
    lst = tmp_path / "l.txt"
    lst.write_text("x.png 1\ny 2\n")
    assert times_for_files([tmp_path / "x.png", tmp_path / "y.png"], lst).tolist() == [1.0, 2.0]
    with pytest.raises(InputError, match="z.png: not listed"):
        times_for_files([tmp_path / "z.png"], lst)
    assert times_for_files(["a", "b"], None, [0.5, 0.25]).tolist() == [0.5, 0.25]
    with pytest.raises(InputError, match="no exposure time in EXIF"):
        times_for_files(["a", "b"], None, [0.5, None])


def test_taipei_list_file(shared_data):
    table = read_exposure_list(shared_data / "stacks" / "taipei" / "image_list.txt")
    assert len(table) == 10
    assert table["DSC_0058.png"] == 32.0 and table["DSC_0067.png"] == 0.0625


def test_csv_round_trip_and_errors(tmp_path):
    curve = true_response("s-curve").balanced((1.1, 1.0, 0.9))
    p = tmp_path / "c.csv"
    save_response_csv(p, curve)
    assert p.read_text().splitlines()[0] == "z,g_r,g_g,g_b"
    back = load_response_csv(p)
    assert back.bit_depth == 8 and np.allclose(back.g, curve.g, atol=1e-7) and np.array_equal(back.z, curve.z)
    binned = ResponseCurve((np.arange(256) + 0.5) * 256 - 0.5, np.linspace(-5, 3, 256), bit_depth=16)
    save_response_csv(p, binned)
    back16 = load_response_csv(p)
    assert back16.bit_depth == 16 and np.allclose(back16.z, binned.z)
    for text, match in [
        ("", "empty"),
        ("a,b,c,d\n1,2,3,4\n", "expected the header"),
        ("z,g_r,g_g,g_b\n0,1,2,x\n1,1,1,1\n2,2,2,2\n", "line 2"),
        ("z,g_r,g_g,g_b\n0,1,2,3\n0,1,2,3\n1,2,3,4\n", "increase"),
        ("z,g_r,g_g,g_b\n0,1,2,nan\n1,1,1,1\n2,2,2,2\n", "NaN"),
        ("z,g_r,g_g,g_b\n0,1,2,3\n", "at least 3 rows"),
    ]:
        bad = tmp_path / "bad.csv"
        bad.write_text(text)
        with pytest.raises(FormatError, match=match):
            load_response_csv(bad)
    with pytest.raises(InputError, match="no such"):
        load_response_csv(tmp_path / "missing.csv")


def test_monotonicity_report():
    g = np.linspace(-5, 2, 256)
    assert ResponseCurve(np.arange(256), g).monotonicity().is_monotone
    g2 = g.copy()
    g2[100] = g2[102]
    rep = ResponseCurve(np.arange(256), g2).monotonicity()
    assert not rep.is_monotone and rep.violations.tolist() == [1, 1, 1] and "NOT monotone" in str(rep)


def test_plot_png(tmp_path):
    p = tmp_path / "curve.png"
    plot_response(p, true_response("film").balanced((4.0, 1.0, 0.25)))
    im = read_ldr(p).codes
    assert im.shape == (420, 640, 3)
    # red, green and blue traces are drawn (pure-ish colours present)
    assert np.any((im[..., 0] > 180) & (im[..., 1] < 80))
    assert np.any((im[..., 2] > 180) & (im[..., 0] < 80))


def test_mtb_recovers_translations():
    big = scene(136, 168, seed=7)
    times = bracket_times(big, 5, 1.0)
    st = make_stack(big, times, "gamma", seed=1)
    shifts_true = [(0, 0), (3, -2), (0, 0), (-5, 4), (7, 6)]
    h, w = 96, 128
    crops = []
    for c, (dy, dx) in zip(st.codes, shifts_true):
        # exposure content moved by (dy, dx): crop window moved by the opposite amount
        y0, x0 = 20 - dy, 20 - dx
        crops.append(np.ascontiguousarray(c[y0 : y0 + h, x0 : x0 + w]))
    found = mtb_shifts(crops, reference=0)
    # the shift that undoes each displacement
    assert found.tolist() == [[-dy, -dx] for dy, dx in shifts_true]
    aligned, box = apply_shifts(crops, found)
    assert box == (5, h - 7, 2, w - 6)
    ref = st.codes[2][20 + box[0] : 20 + box[1], 20 + box[2] : 20 + box[3]]
    assert np.array_equal(aligned[2], ref)
    res = merge_exposures(crops, times, align=True)
    assert res.radiance.shape == (box[1] - box[0], box[3] - box[2], 3) and res.crop == box


def test_write_stack_round_trip(tmp_path):
    rad = scene(24, 32)
    st = make_stack(rad, [1 / 250, 1 / 60, 1 / 15], "gamma")
    paths = write_stack(tmp_path, st)
    table = read_exposure_list(tmp_path / "image_list.txt")
    assert table["exposure_00.png"] == pytest.approx(1 / 250)
    stack = as_stack(paths, times_for_files(paths, tmp_path / "image_list.txt"))
    assert all(np.array_equal(a, b) for a, b in zip(stack.codes, st.codes))


def test_taipei_merges_finite_and_monotone(shared_data):
    folder = shared_data / "stacks" / "taipei"
    paths = sorted(folder.glob("DSC_*.png"))
    times = times_for_files(paths, folder / "image_list.txt")
    stack = as_stack(paths, times)
    curve = recover_response(stack)
    assert curve.monotonicity().is_monotone
    res = merge_exposures(stack, response=curve)
    assert res.radiance.shape == (510, 768, 3)
    assert np.all(np.isfinite(res.radiance)) and np.all(res.radiance > 0)
    # in every exposure, a higher green code means a higher median merged radiance
    for j in (2, 5, 8):
        z = stack.codes[j][..., 1].ravel()
        e = res.radiance[..., 1].ravel()
        codes = [k for k in range(10, 245) if np.count_nonzero(z == k) >= 20]
        med = [np.median(e[z == k]) for k in codes]
        assert len(codes) >= 15 and spearmanr(codes, med).statistic > 0.99
    rob = merge_exposures(stack, method="robertson2003")
    # Robertson has no smoothness prior: on this real stack its curve zig-zags (reported, not hidden)
    assert np.all(np.isfinite(rob.radiance)) and np.all(rob.radiance > 0)
