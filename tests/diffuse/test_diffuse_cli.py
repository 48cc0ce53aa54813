"""``relightviewer probe diffuse``: outputs, layouts, the SH file, user errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.diffuse.sh import read_sh_json
from relightviewer.imageio import read_image, write_image


@pytest.fixture()
def white(tmp_path):
    path = tmp_path / "white.hdr"
    write_image(path, np.ones((32, 64, 3), np.float32))
    return path


@pytest.mark.parametrize("method", ["sh", "exact", "auto"])
def test_white_furnace_through_the_cli(tmp_path, white, method):
    out = tmp_path / f"e_{method}.exr"
    assert main(["probe", "diffuse", str(white), "-o", str(out), "--method", method, "--size", "8", "-q"]) == 0
    e = read_image(out)
    assert e.shape == (8, 16, 3)
    np.testing.assert_allclose(e, np.pi, rtol=2e-4)


def test_faces_cross_and_sh_json(tmp_path, white, capsys):
    out = tmp_path / "e.hdr"
    js = tmp_path / "c.json"
    assert main(["probe", "diffuse", str(white), "-o", str(out), "--to", "faces", "--size", "4", "--method", "sh",
                 "--sh-out", str(js)]) == 0
    said = capsys.readouterr().out
    assert "SH order 2" in said and "9 SH coefficients" in said
    for face in ("px", "nx", "py", "ny", "pz", "nz"):
        np.testing.assert_allclose(read_image(tmp_path / f"e_{face}.hdr"), np.pi, rtol=1e-2)  # RGBE: 8-bit mantissa
    doc = read_sh_json(js)
    np.testing.assert_allclose(doc["glsl"][0], np.pi, rtol=1e-6)  # E_0 · Y_0 = π for white light
    np.testing.assert_allclose(doc["glsl"][1:], 0, atol=1e-9)
    cross = tmp_path / "cross.exr"
    assert main(["probe", "diffuse", str(white), "-o", str(cross), "--to", "cross-v", "--size", "4", "-q"]) == 0
    assert read_image(cross).shape == (16, 12, 3)


def test_sh_out_alone_with_dering(tmp_path):
    probe = np.full((32, 64, 3), 0.2, np.float32)
    probe[8, 20] = 4e5
    path = tmp_path / "sun.exr"
    write_image(path, probe)
    js = tmp_path / "sun.json"
    assert main(["probe", "diffuse", str(path), "--sh-out", str(js), "--window", "dering", "-q"]) == 0
    doc = json.loads(js.read_text())
    assert doc["window"] == "dering" and min(doc["min_irradiance"]) >= -1e-9
    assert len(doc["glsl"]) == 9 and "vec3 sh9Irradiance" in doc["glsl_source"]


def test_user_errors_exit_2(tmp_path, white, capsys):
    assert main(["probe", "diffuse", str(white), "-o", str(white)]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert main(["probe", "diffuse", str(tmp_path / "missing.hdr"), "-o", str(tmp_path / "x.hdr")]) == 2
    assert "missing.hdr" in capsys.readouterr().err
    assert main(["probe", "diffuse", str(white)]) == 2
    assert "nothing to write" in capsys.readouterr().err
    assert main(["probe", "diffuse", str(white), "-o", str(tmp_path / "y.hdr"), "--size", "0"]) == 2
    assert main(["probe", "diffuse", str(white), "-o", str(tmp_path / "y.hdr"), "--source-height", "8"]) == 2
    assert "--method exact" in capsys.readouterr().err
    assert main(["probe", "diffuse", str(white), "-o", str(tmp_path / "y.txt"), "-q"]) == 2
    assert not (tmp_path / "y.hdr").exists()
