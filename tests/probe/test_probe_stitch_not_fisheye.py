"""``probe stitch --dual`` refuses an ordinary photo: no fisheye circle in either half (#17 item 5)."""

from __future__ import annotations

import numpy as np

from relightviewer.cli import main
from relightviewer.imageio import write_image


def _ordinary_photo(h=240, w=480):
    """A landscape: bright sky, a darker ground, a house, noise — no dark frame around a circle."""
    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[0:h, 0:w]
    img = np.empty((h, w, 3), np.float32)
    sky = yy < 0.45 * h
    img[sky] = (0.55, 0.7, 0.95)
    img[~sky] = (0.25, 0.3, 0.12)
    img[(xx > 300) & (xx < 380) & (yy > 70) & (yy < 150)] = (0.6, 0.35, 0.3)
    img *= (0.9 + 0.2 * rng.random((h, w, 1))).astype(np.float32)
    return img


def test_dual_stitch_of_an_ordinary_photo_is_refused(tmp_path, capsys):
    photo = tmp_path / "holiday.png"
    write_image(photo, _ordinary_photo())
    out = tmp_path / "probe.hdr"
    assert main(["probe", "stitch", "--dual", str(photo), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no fisheye image circle" in err and "--circle" in err and "Traceback" not in err
    assert "r=" not in err  # no absurd radius printed
    assert not out.exists()
    # with the circles given, the user decides: it runs
    assert main(["probe", "stitch", "--dual", str(photo), "--circle", "120,120,120", "--circle", "360,120,120",
                 "--size", "16", "-o", str(out)]) == 0
    assert out.exists()
