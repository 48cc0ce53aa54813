"""``relightviewer reflectance``: LDR and HDR inputs, illumination images, rectification, errors."""

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.imageio import read_image, write_image
from relightviewer.intrinsic import lmse, synthetic_wall


@pytest.fixture(scope="module")
def ldr_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("ldr")
    seq = synthetic_wall(60, 80, n_images=9, seed=21, quantize_bits=8, exposure=0.4)
    paths = []
    for t, im in enumerate(seq.images):
        p = d / f"shot{t:02d}.png"
        write_image(p, im)
        paths.append(p)
    return seq, paths


@pytest.fixture(scope="module")
def hdr_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("hdr")
    seq = synthetic_wall(60, 80, n_images=7, seed=22)
    paths = []
    for t, im in enumerate(seq.images):
        p = d / f"hdr{t}.exr"
        write_image(p, im)
        paths.append(p)
    return seq, paths


def test_hdr_inputs_give_hdr_reflectance_and_illumination(hdr_files, tmp_path):
    seq, paths = hdr_files
    out = tmp_path / "refl.exr"
    rc = main(["reflectance", *map(str, paths), "-o", str(out), "--illumination-dir", str(tmp_path / "ill"), "-q"])
    assert rc == 0
    r = read_image(out)
    assert lmse(seq.albedo, r) < 1e-6
    ill = [read_image(tmp_path / "ill" / f"hdr{t}_illum.exr") for t in range(len(paths))]
    for t in (0, 3):
        np.testing.assert_allclose(ill[t] * r, seq.images[t], rtol=1e-5)


def test_ldr_inputs_with_srgb_and_folder_input(ldr_files, tmp_path):
    seq, paths = ldr_files
    out = tmp_path / "r.exr"
    assert main(["reflectance", str(paths[0].parent), "-o", str(out), "-q"]) == 0
    r_codes = read_image(out)
    assert main(["reflectance", *map(str, paths), "-o", str(out), "--linearize", "gamma:2.2", "-q"]) == 0
    r_gamma = read_image(out)
    # Weiss is equivariant under a power law on every input: the two agree up to the exponent.
    lg, lc = np.log(r_gamma.astype(np.float64)), np.log(r_codes.astype(np.float64))
    d = lg - 2.2 * lc
    assert np.abs(d - d.mean(axis=(0, 1))).max() < 1e-3
    assert lmse(seq.albedo, r_codes) < 0.05 * lmse(seq.albedo, np.max(seq.images, axis=0))


def test_response_curve_csv(ldr_files, tmp_path):
    _, paths = ldr_files
    curve = tmp_path / "curve.csv"
    z = np.arange(256)
    g = np.log(np.maximum(z, 0.5) / 255.0) * 2.0  # the response of a gamma-2 camera
    curve.write_text("z,g_r,g_g,g_b\n" + "".join(f"{k},{v},{v},{v}\n" for k, v in zip(z, g)))
    out = tmp_path / "r.exr"
    assert main(["reflectance", *map(str, paths), "-o", str(out), "--linearize", str(curve), "-q"]) == 0
    r_curve = read_image(out)
    assert main(["reflectance", *map(str, paths), "-o", str(out), "--linearize", "gamma:2", "-q"]) == 0
    np.testing.assert_allclose(r_curve, read_image(out), rtol=1e-4)


def test_rectify_and_mask(hdr_files, tmp_path):
    _, paths = hdr_files
    mask = np.ones((60, 80, 3), np.float32)
    mask[10:20, 10:30] = 0.0
    write_image(tmp_path / "mask.png", mask)
    out = tmp_path / "wall.exr"
    args = ["reflectance", *map(str, paths), "-o", str(out), "--mask", str(tmp_path / "mask.png")]
    args += ["--rectify", "0,0,80,0,80,60,0,60", "--size", "40x30", "-q"]
    assert main(args) == 0
    r = read_image(out)
    assert r.shape == (30, 40, 3) and np.all(np.isfinite(r)) and np.all(r > 0)


def test_user_errors_exit_with_status_2(hdr_files, ldr_files, tmp_path, capsys):
    _, hp = hdr_files
    _, lp = ldr_files
    cases = [
        [str(hp[0]), "-o", str(tmp_path / "x.exr")],  # one image
        [str(hp[0]), str(lp[0]), "-o", str(tmp_path / "x.exr")],  # HDR mixed with LDR
        [*map(str, hp), "-o", str(hp[0])],  # would overwrite an input
        [*map(str, hp), "-o", str(tmp_path / "x.exr"), "--rectify", "1,2,3"],
        [*map(str, hp), "-o", str(tmp_path / "x.exr"), "--size", "10x10"],
        [*map(str, hp), "-o", str(tmp_path / "x.exr"), "--linearize", "srgb"],
        [*map(str, lp), "-o", str(tmp_path / "x.exr"), "--linearize", "banana"],
        [str(tmp_path / "missing.png"), str(lp[0]), "-o", str(tmp_path / "x.exr")],
    ]
    for extra in cases:
        assert main(["reflectance", *extra, "-q"]) == 2, extra
        err = capsys.readouterr().err
        assert err.startswith("relightviewer reflectance: error:") and err.count("\n") == 1
    write_image(tmp_path / "small.png", np.ones((10, 10, 3), np.float32))
    assert (
        main(["reflectance", *map(str, lp), "-o", str(tmp_path / "x.exr"), "--mask", str(tmp_path / "small.png")]) == 2
    )
    assert "small.png" in capsys.readouterr().err


def test_rectified_illumination_baselines_and_options(hdr_files, ldr_files, tmp_path):
    seq, paths = hdr_files
    out = tmp_path / "wall.exr"
    args = ["reflectance", *map(str, paths), "-o", str(out), "--rectify", "0,0,80,0,80,60,0,60"]
    args += ["--size", "80x60", "--illumination-dir", str(tmp_path / "ill"), "-q"]
    assert main(args) == 0
    # The identity quadrilateral: rectified outputs equal the unrectified estimate.
    r = read_image(out)
    assert lmse(seq.albedo, r) < 1e-6
    ill = read_image(tmp_path / "ill" / "hdr2_illum.exr")
    np.testing.assert_allclose(ill * r, seq.images[2], rtol=1e-4)
    for method in ("median", "max"):
        assert main(["reflectance", *map(str, paths), "-o", str(out), "--method", method, "-q"]) == 0
        assert lmse(seq.albedo, read_image(out)) > 1e-4
    assert main(["reflectance", *map(str, paths), "-o", str(out), "--max-value", "1e6", "-q"]) == 0
    _, lp = ldr_files
    assert main(["reflectance", *map(str, lp), "-o", str(out), "--gamma", "2.2", "-q"]) == 0
    g = read_image(out)
    assert main(["reflectance", *map(str, lp), "-o", str(out), "--linearize", "gamma:2.2", "-q"]) == 0
    np.testing.assert_array_equal(g, read_image(out))
    assert main(["reflectance", *map(str, lp), "-o", str(out), "--gamma", "2.2", "--linearize", "srgb", "-q"]) == 2
