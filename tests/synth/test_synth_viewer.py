"""The viewer's offscreen renderer draws the committed default scene (EGL, llvmpipe)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gl

ASSETS = Path(__file__).resolve().parents[2] / "assets" / "default_scene"


def _render(tmp_path: Path, wall: str, capsys) -> np.ndarray:
    from relightviewer.cli import main
    from relightviewer.imageio import read_image

    out = tmp_path / f"{wall}.png"
    # in this process, as the render tests do (EGL, never a window): three renders share the
    # imports and the lighting session's memo of the default sky
    rc = main(["render", "-o", str(out), "--scene", str(ASSETS), "--size", "160x100", "--camera", "0,8",
               "--exposure", "-2", "--wall", wall, "-q"])  # fmt: skip
    err = capsys.readouterr().err
    if rc != 0 and "EGL" in err:
        pytest.skip(f"no headless GL here: {err.strip()[-200:]}")
    assert rc == 0, err
    return read_image(out)


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_default_scene_renders_with_each_wall_map(tmp_path, capsys):
    images = {w: _render(tmp_path, w, capsys) for w in ("texture", "reflectance", "radiance")}
    for w, img in images.items():
        assert img.shape == (100, 160, 3)
        centre = img[40:63, 45:115]  # the south facade fills the middle of the frame
        assert 0.05 < centre.mean() < 0.95, w  # neither black nor blown out at -2 EV
        assert centre.std() > 0.02, w  # windows and siding, not a flat colour
    # The three texture maps are different images on the same wall.
    assert np.abs(images["texture"] - images["radiance"]).mean() > 1e-3
    assert np.abs(images["reflectance"] - images["radiance"]).mean() > 1e-3
