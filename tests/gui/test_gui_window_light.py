"""The exposure "auto" button and the "sun shadows" checkbox clicked in the real window (Xvfb),
through the ``--script`` hook: started at +5 stops (burnt out), *auto* brings the key-value
exposure, the checkbox turns the sun's shadow map on and changes the picture."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from relightviewer.imageio import read_image

pytestmark = pytest.mark.window


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run is not installed; the window test needs a virtual display")
    d = tmp_path_factory.mktemp("window_light")
    f = str(d)
    steps = [
        {"wait": 3},
        {"wait_jobs": 30},  # the sun look-up of the default probe
        {"wait": 2},
        {"report": f"{f}/r0.json"},
        {"screenshot": {"png": f"{f}/a.png"}},
        {"wait": 1},
        {"click_item": {"item": "auto_exposure", "fx": 0.5}},
        {"wait": 3},
        {"report": f"{f}/r1.json"},
        {"screenshot": {"png": f"{f}/b.png"}},
        {"wait": 1},
        {"click_item": {"item": "sun_shadows", "fx": 0.04}},
        {"wait": 3},
        {"report": f"{f}/r2.json"},
        {"screenshot": {"png": f"{f}/c.png"}},
        {"wait": 1},
        {"wait_jobs": 20},
    ]
    script = d / "script.json"
    script.write_text(json.dumps({"timeout": 90, "steps": steps}))
    env = dict(os.environ)
    env.pop("MODERNGL_WINDOW", None)
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", sys.executable, "-m", "relightviewer", "view",
           "--size", "960x540", "--script", str(script), "--no-vsync", "--exposure", "5"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env, cwd=d)
    assert proc.returncode == 0, f"viewer failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    reports = [json.loads((d / f"r{i}.json").read_text()) for i in range(3)]
    return d, reports


def _img(path):
    return (read_image(path) * 255).round()


def test_auto_button_sets_the_key_value_exposure(run):
    d, (r0, r1, _) = run
    assert r0["settings"]["exposure"] == 5.0  # --exposure given: no automatic exposure at start
    assert not r0["auto_exposure_pending"]
    e = r1["settings"]["exposure"]
    assert -6 < e < 2 and e != 5.0, r1["messages"]
    assert "0.18" in r1["auto_exposure_info"]
    a, b = _img(d / "a.png"), _img(d / "b.png")
    assert (a.max(axis=2) >= 255).mean() > 2 * (b.max(axis=2) >= 255).mean()  # far fewer burnt pixels


def test_sun_shadows_checkbox_turns_shadows_on(run):
    d, (r0, r1, r2) = run
    assert r0["sun_available"] is True  # the default scene's noon sky has a sun
    assert not r1["settings"]["sun_shadows"] and r2["settings"]["sun_shadows"]
    b, c = _img(d / "b.png"), _img(d / "c.png")
    assert (np.abs(c - b).max(axis=2) > 8).mean() > 0.003  # the building's shadow appears
    assert not [m for m in r2["messages"] if m[0] == "error"], r2["messages"]
