"""Angular and mirror-ball outputs are 0 outside the disk (issue #17 item 4)."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.probe.convert import convert_probe, probe_power
from relightviewer.probe.layouts import disk_coordinates


def _outside(n):
    """Pixels whose whole square lies outside the unit disk, and those whose centre does."""
    a, b = disk_coordinates(n)
    h = 1.0 / n
    wholly = np.hypot(np.maximum(np.abs(a) - h, 0.0), np.maximum(np.abs(b) - h, 0.0)) >= 1.0
    return wholly, np.hypot(a, b) > 1.0


@pytest.mark.parametrize("layout", ["mirrorball", "angular"])
@pytest.mark.parametrize("n", [16, 64, 257])
def test_pixels_outside_the_disk_are_zero(layout, n):
    ll = np.full((32, 64, 3), 0.5, np.float32)
    ll[:16] = 2.0  # bright sky, dark ground: the rim (the ball's −Z) is not black
    out = convert_probe(ll, "latlong", layout, size=n)
    wholly, centre_out = _outside(n)
    assert np.all(out[wholly] == 0.0)
    # only pixels the rim cuts (partly inside) may hold light among those with outside centres
    partial = centre_out & ~wholly
    assert np.all(out[centre_out & ~partial] == 0.0)
    assert (out[partial] > 0).any()
    # and the power is still the lat-long's
    np.testing.assert_allclose(probe_power(out, layout), probe_power(ll, "latlong"), rtol=5e-3)


def test_cli_mirrorball_output_is_clean(tmp_path):
    from relightviewer.cli import main
    from relightviewer.imageio import read_image, write_image

    write_image(tmp_path / "sky.hdr", np.ones((64, 128, 3), np.float32))
    assert main(["probe", "convert", str(tmp_path / "sky.hdr"), "--to", "mirrorball", "--size", "100", "-o",
                 str(tmp_path / "ball.exr")]) == 0
    ball = read_image(tmp_path / "ball.exr")
    assert np.all(ball[_outside(100)[0]] == 0.0)
