"""The exposure "auto" button and the "sun shadows" checkbox clicked in the real window (Xvfb),
through the ``--script`` hook: started at +5 stops (burnt out), *auto* brings the key-value
exposure, the checkbox turns the sun's shadow map on and changes the picture.  Then the
Rectify-wall-photo window: a photo opened in it, four corners clicked on its image, Rectify
loads the wall's reflectance slot."""

from __future__ import annotations

import json

import numpy as np
import pytest
from gl_script import img, run_viewer_script

from relightviewer.imageio import write_image

pytestmark = [pytest.mark.window, pytest.mark.slow]  # a real window under Xvfb (4-6 s)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("window_light")
    f = str(d)
    photo = np.zeros((120, 160, 3), np.uint8)
    photo[:, :, 0] = np.linspace(0, 255, 160).astype(np.uint8)[None, :]
    photo[:, :, 2] = 200
    write_image(d / "wall.png", photo)
    corners = [(0.25, 0.2), (0.75, 0.2), (0.75, 0.8), (0.25, 0.8)]
    steps = [
        {"wait": 3},
        {"wait_jobs": 30},  # the sun look-up of the default probe
        {"call": ["lighting.set_sun_shadows", False]},  # on by default: the click below turns them on again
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
        {"call": ["rectify_window.open_file", f"{f}/wall.png"]},
        {"wait_jobs": 20},
        {"wait": 3},
        *[{"click_item": {"item": "rectify_canvas", "fx": fx, "fy": fy}} for fx, fy in corners],
        {"wait": 2},
        {"report": f"{f}/r3.json"},
        {"grab_window": f"{f}/picker.png"},
        {"click_item": {"item": "rectify_run", "fx": 0.5}},
        {"wait": 1},
        {"wait_jobs": 20},
        {"wait": 2},
        {"report": f"{f}/r4.json"},
    ]
    run_viewer_script(d, steps, (960, 540), exposure=5)
    reports = [json.loads((d / f"r{i}.json").read_text()) for i in range(5)]
    return d, reports


def test_auto_button_sets_the_key_value_exposure(run):
    d, (r0, r1, *_) = run
    assert r0["settings"]["exposure"] == 5.0  # --exposure given: no automatic exposure at start
    assert not r0["auto_exposure_pending"]
    e = r1["settings"]["exposure"]
    assert -6 < e < 2 and e != 5.0, r1["messages"]
    assert "0.18" in r1["auto_exposure_info"]
    assert "auto: model (" in r1["auto_exposure_info"]  # metered on the building, not the sky
    a, b = img(d / "a.png"), img(d / "b.png")
    assert (a.max(axis=2) >= 255).mean() > 2 * (b.max(axis=2) >= 255).mean()  # far fewer burnt pixels


def test_sun_shadows_checkbox_turns_shadows_on(run):
    d, (r0, r1, r2, *_) = run
    assert r0["sun_available"] is True  # the default scene's noon sky has a sun
    assert not r1["settings"]["sun_shadows"] and r2["settings"]["sun_shadows"]
    b, c = img(d / "b.png"), img(d / "c.png")
    assert (np.abs(c - b).max(axis=2) > 8).mean() > 0.003  # the building's shadow appears
    assert not [m for m in r2["messages"] if m[0] == "error"], r2["messages"]


def test_corners_clicked_in_the_rectify_window(run):
    d, (*_, r3, r4) = run
    picker = r3["picker"]
    assert picker is not None and picker["name"] == "wall.png", r3["messages"]
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = picker["corners"]  # clicked TL, TR, BR, BL of a rectangle
    assert picker["problem"] is None
    assert x0 == x3 and x1 == x2 and y0 == y1 and y2 == y3 and x1 > x0 and y3 > y0
    assert 0 < x0 and x1 < 160 and 0 < y0 and y3 < 120
    assert r4["settings"]["wall_mode"] == "reflectance"
    assert any("wall.png rectified to" in m[1] for m in r4["messages"]), r4["messages"]
    grab = img(d / "picker.png")
    assert (grab[..., 2] > 150).mean() > 0.02  # the blue photo shows in the window
