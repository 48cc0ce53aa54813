"""``reflectance --rectify`` warns when the texture upsamples the wall region above 2× (#17 item 8)."""

from __future__ import annotations

import numpy as np

from relightviewer.cli import main
from relightviewer.imageio import write_image


def _photos(tmp_path, n=3):
    rng = np.random.default_rng(1)
    albedo = 0.2 + 0.6 * rng.random((60, 80, 3)).astype(np.float32)
    paths = []
    for k in range(n):
        light = (0.5 + 0.5 * k) * np.ones((60, 80, 1), np.float32)
        p = tmp_path / f"wall{k}.exr"
        write_image(p, albedo * light)
        paths.append(str(p))
    return paths


def test_upsampling_warning(tmp_path, capsys):
    paths = _photos(tmp_path)
    region = ["--rectify", "10,10,40,10,40,30,10,30"]  # a 30x20 region
    assert main(["reflectance", *paths, "-o", str(tmp_path / "a.exr"), *region, "--size", "320x200", "-q"]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "30x20 photo pixels" in err and "10.7x" in err and "60x40" in err
    assert err.count("\n") == 1  # one line
    # 2x and below: silent
    assert main(["reflectance", *paths, "-o", str(tmp_path / "b.exr"), *region, "--size", "60x40", "-q"]) == 0
    assert "warning" not in capsys.readouterr().err
    # the default size (the region's own) is silent too
    assert main(["reflectance", *paths, "-o", str(tmp_path / "c.exr"), *region, "-q"]) == 0
    assert "warning" not in capsys.readouterr().err
