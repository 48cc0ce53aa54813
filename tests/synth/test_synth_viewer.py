"""The viewer's offscreen renderer draws the committed default scene (EGL, llvmpipe)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gl

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "default_scene"


def _render(tmp_path: Path, wall: str) -> np.ndarray:
    from relightviewer.imageio import read_image

    out = tmp_path / f"{wall}.png"
    # A subprocess keeps the EGL context out of the test process (no EGL/GLX mix with GUI tests).
    cmd = [sys.executable, "-m", "relightviewer", "render", "-o", str(out), "--scene", str(ASSETS),
           "--size", "160x100", "--camera", "0,8", "--exposure", "-2", "--wall", wall, "-q"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 and "EGL" in proc.stderr:
        pytest.skip(f"no headless GL here: {proc.stderr.strip()[-200:]}")
    assert proc.returncode == 0, proc.stderr
    return read_image(out)


@pytest.mark.slow  # four offscreen renders: 4-9 s
def test_default_scene_renders_with_each_wall_map(tmp_path):
    images = {w: _render(tmp_path, w) for w in ("texture", "reflectance", "radiance")}
    for w, img in images.items():
        assert img.shape == (100, 160, 3)
        centre = img[40:63, 45:115]  # the south facade fills the middle of the frame
        assert 0.05 < centre.mean() < 0.95, w  # neither black nor blown out at -2 EV
        assert centre.std() > 0.02, w  # windows and siding, not a flat colour
    # The three texture maps are different images on the same wall.
    assert np.abs(images["texture"] - images["radiance"]).mean() > 1e-3
    assert np.abs(images["reflectance"] - images["radiance"]).mean() > 1e-3
