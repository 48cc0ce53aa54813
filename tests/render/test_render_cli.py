"""``relightviewer render``: files written, options honoured, user errors exit 2 naming the file."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.imageio import read_image, write_image
from relightviewer.render.tonemap import tonemap_reference

pytestmark = pytest.mark.gl


def test_render_default_scene_png_and_exr(tmp_path, gl_ctx):
    png, exr = tmp_path / "shot.png", tmp_path / "shot.exr"
    rc = main(["render", "-q", "-o", str(png), "--hdr-out", str(exr), "--size", "96x54",
               "--exposure", "-1", "--gamma", "2.2", "--camera", "20,10", "--wall", "compare"])
    assert rc == 0
    ldr = read_image(png)
    hdr = read_image(exr)
    assert ldr.shape == (54, 96, 3) and hdr.shape == (54, 96, 3)
    assert ldr.std() > 0.02
    # the PNG is the EXR through the thesis's equation
    codes = np.rint(ldr * 255).astype(int)
    assert np.abs(codes - tonemap_reference(hdr, -1.0, 2.2).astype(int)).max() <= 1


def test_render_with_probe_and_model(tmp_path, shared_data, gl_ctx):
    house = shared_data / "models" / "family-houses"
    out = tmp_path / "house.png"
    rc = main(["render", "-q", "-o", str(out), "--size", "64x48", "--probe",
               str(shared_data / "probes" / "forest_slope_1k.hdr"), "--model", str(house / "house1_baked.obj"),
               "--texture", str(house / "house_a_bake.png"), "--camera", "45,20,40", "--tonemap", "aces"])
    assert rc == 0
    assert read_image(out).std() > 0.02


def test_render_refuses_to_overwrite_its_probe(tmp_path, capsys, gl_ctx):
    probe = tmp_path / "sky.png"
    write_image(probe, np.full((8, 16, 3), 0.5, np.float32))
    rc = main(["render", "-q", "-o", str(probe), "--probe", str(probe), "--size", "8x8"])
    assert rc == 2
    assert "sky.png" in capsys.readouterr().err


def test_render_errors_name_the_problem(tmp_path, capsys, gl_ctx):
    rc = main(["render", "-q", "-o", str(tmp_path / "x.exr")])
    assert rc == 2 and "x.exr" in capsys.readouterr().err
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--model", str(tmp_path / "missing.obj")])
    assert rc == 2 and "missing.obj" in capsys.readouterr().err
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--gamma", "0"])
    assert rc == 2 and "gamma" in capsys.readouterr().err
    rc = main(["render", "-q", "-o", str(tmp_path / "x.png"), "--probe-name", "nope"])
    assert rc == 2 and "nope" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["render", "-o", str(tmp_path / "x.png"), "--size", "big"])
    assert not (tmp_path / "x.png").exists()
