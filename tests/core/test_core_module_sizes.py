"""Structural goals of issue #13: the renderer only draws and the app state only coordinates.

SceneRenderer (render/renderer.py) and AppState (gui/state.py) are each kept within 600 lines; a
feature that needs more belongs in its own module (the lighting session, a gui/ controller).
"""

from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "relightviewer"
LIMIT = 600


@pytest.mark.parametrize("relative", ["render/renderer.py", "gui/state.py"])
def test_module_stays_within_the_line_budget(relative):
    lines = (PACKAGE / relative).read_text(encoding="utf-8").count("\n")
    assert lines <= LIMIT, f"{relative} has {lines} lines (limit {LIMIT}): move a feature into its own module"
