"""render --hour by clock time at a place (the viewer's clock-time slider, headless)."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.imageio import read_image
from relightviewer.lighting.clock import DEFAULT_PLACE


@pytest.mark.slow  # three default-scene renders: 5-9 s on the VM
def test_render_hour_at_a_place_is_clock_time(tmp_path, gl_ctx):
    common = ["--size", "48x32", "--exposure", "0", "--no-occlusion", "--sun-shadows", "-q"]

    def frame(name, *extra):
        out = tmp_path / f"{name}.exr"
        assert main(["render", "-o", str(tmp_path / f"{name}.png"), "--hdr-out", str(out), *common, *extra]) == 0
        return read_image(out)

    solar = frame("solar10", "--hour", "10")
    # the default place's clock time of solar 10:00 lights the same probes with SPA's sun (0.9 deg
    # from the scene's own, a declination formula): nearly the same frame
    clock = DEFAULT_PLACE.clock_hour(10.0)
    at_place = frame("clock", "--hour", f"{clock:.6f}", "--lat", "36.99", "--lon", "-122.06")
    assert 0 < np.abs(at_place - solar).mean() < 0.02 * solar.mean()  # 0.7 % measured: SPA's sun, not the probes'

    # far north in June the sun at that clock time stands elsewhere: the shadows move
    north = frame("north", "--hour", f"{clock:.6f}", "--lat", "69.6", "--lon", "18.9", "--date", "2026-06-21",
                  "--utc-offset", "+02:00")  # fmt: skip
    assert np.abs(north - solar).mean() > 5 * np.abs(at_place - solar).mean()
