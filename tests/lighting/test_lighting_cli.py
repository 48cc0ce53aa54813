"""``relightviewer probe blend``: outputs agree with the library, inputs are protected, errors are one line."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.diffuse.exact import exact_irradiance_map
from relightviewer.diffuse.sh import read_sh_json, sh_irradiance_coeffs, sh_irradiance_map, sh_project
from relightviewer.imageio import read_image, write_image
from relightviewer.probe.layouts import latlong_directions


def probe(height, sun=None, level=1.0):
    d = latlong_directions(height)
    out = (level * np.where(d[..., 1:2] > 0, 0.5 + 0.5 * d[..., 1:2], 0.2) * np.array([0.5, 0.7, 1.0])).astype(
        np.float32)
    if sun is not None:
        out[sun] = 1e5
    return out


@pytest.fixture()
def pair(tmp_path):
    a, b = probe(32, (6, 20)), probe(32, level=2.0)
    pa, pb = tmp_path / "sunny.exr", tmp_path / "overcast.exr"
    write_image(pa, a)
    write_image(pb, b)
    return a, b, pa, pb


def test_blend_with_sh_and_diffuse_outputs(tmp_path, pair, capsys):
    a, b, pa, pb = pair
    out, e, js = tmp_path / "hazy.exr", tmp_path / "hazy_e.exr", tmp_path / "hazy.json"
    assert main(["probe", "blend", str(pa), str(pb), "--weight", "0.25", "-o", str(out), "--diffuse-out", str(e),
                 "--sh-out", str(js), "--size", "8"]) == 0
    said = capsys.readouterr()
    assert "75.0 % A + 25.0 % B" in said.out and "probe blend:" in said.err  # report + progress
    blended = 0.75 * a.astype(np.float64) + 0.25 * b
    np.testing.assert_allclose(read_image(out), blended, rtol=1e-6)
    doc = read_sh_json(js)
    np.testing.assert_allclose(doc["radiance"], sh_project(blended.astype(np.float32)), rtol=0,
                               atol=1e-6 * np.abs(doc["radiance"]).max())
    want = sh_irradiance_map(sh_irradiance_coeffs(sh_project(blended.astype(np.float32))), "latlong", 8)
    np.testing.assert_allclose(read_image(e), want, rtol=1e-5, atol=1e-6 * want.max())


def test_blend_of_existing_diffuse_probes_and_coefficient_files(tmp_path, pair):
    a, b, pa, pb = pair
    da, db = tmp_path / "a_e.exr", tmp_path / "b_e.exr"
    write_image(da, exact_irradiance_map(a, "latlong", 8))
    write_image(db, exact_irradiance_map(b, "latlong", 8))
    e = tmp_path / "ab_e.exr"
    assert main(["probe", "blend", str(pa), str(pb), "-w", "0.6", "--diffuse-out", str(e),
                 "--diffuse-from", str(da), str(db), "-q"]) == 0
    direct = exact_irradiance_map((0.4 * a.astype(np.float64) + 0.6 * b).astype(np.float32), "latlong", 8)
    np.testing.assert_allclose(read_image(e), direct, rtol=1e-5)  # linearity: nothing recomputed
    ja, jb, jab = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "ab.json"
    assert main(["probe", "diffuse", str(pa), "--method", "sh", "--sh-out", str(ja), "-q"]) == 0
    assert main(["probe", "diffuse", str(pb), "--method", "sh", "--sh-out", str(jb), "-q"]) == 0
    assert main(["probe", "blend", str(pa), str(pb), "-w", "0.6", "--sh-out", str(jab), "--sh-from", str(ja), str(jb),
                 "--window", "dering", "-q"]) == 0
    doc = read_sh_json(jab)
    want = 0.4 * read_sh_json(ja)["radiance"] + 0.6 * read_sh_json(jb)["radiance"]
    np.testing.assert_allclose(doc["radiance"], want, rtol=1e-12)
    assert doc["window"] == "dering"
    np.testing.assert_allclose(doc["irradiance"], sh_irradiance_coeffs(want, "dering"), rtol=1e-9)


def test_exact_method_and_resampling(tmp_path, pair):
    a, _, pa, _ = pair
    small = tmp_path / "small.exr"
    write_image(small, probe(16, level=3.0))
    out, e = tmp_path / "o.exr", tmp_path / "e.exr"
    assert main(["probe", "blend", str(pa), str(small), "-w", "0.5", "-o", str(out), "--diffuse-out", str(e),
                 "--method", "exact", "--size", "4", "-q"]) == 0
    assert read_image(out).shape == a.shape
    np.testing.assert_allclose(read_image(e), exact_irradiance_map(read_image(out), "latlong", 4), rtol=1e-5)


def test_user_errors_are_one_line_with_status_2(tmp_path, pair, capsys):
    _, _, pa, pb = pair
    assert main(["probe", "blend", str(pa), str(pb), "-w", "0.5", "-o", str(pa)]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert main(["probe", "blend", str(pa), str(pb), "-w", "0.5"]) == 2
    assert "nothing to write" in capsys.readouterr().err
    assert main(["probe", "blend", str(pa), str(tmp_path / "nope.exr"), "-w", "0.5", "-o", str(tmp_path / "x.exr")]) \
        == 2
    assert "nope.exr" in capsys.readouterr().err
    assert main(["probe", "blend", str(pa), str(pb), "-w", "0.5", "-o", str(tmp_path / "x.exr"),
                 "--diffuse-out", str(tmp_path / "x.exr")]) == 2
    assert "give each output its own file" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["probe", "blend", str(pa), str(pb), "-w", "1.5", "-o", str(tmp_path / "x.exr")])
    assert exc.value.code == 2 and "outside [0, 1]" in capsys.readouterr().err
    assert not (tmp_path / "x.exr").exists()


def test_help_teaches(capsys):
    with pytest.raises(SystemExit):
        main(["probe", "--help"])
    assert "blend" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["probe", "blend", "--help"])
    text = capsys.readouterr().out
    assert "examples:" in text and "linear" in text and "--diffuse-from" in text
