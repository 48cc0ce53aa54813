"""The real viewer window under Xvfb, in a subprocess, driven by the ``--script`` test hook.

One run of the window plays a script through the window's own event handlers: it draws the
default scene, a left-drag orbits the camera, a click on the exposure slider changes the image,
screenshots (PNG + EXR) are written, a probe opened from a file is loaded by a background job
and a broken one leaves the scene as it was.  The checks read the files and JSON reports back.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from gl_script import img, run_viewer_script

from relightviewer.imageio import read_image, write_image

pytestmark = [pytest.mark.window, pytest.mark.slow]  # a real window under Xvfb (4-6 s)

SIZE = (960, 540)

# a 2 m box with normals and UVs (a user's model)
BOX_OBJ = "\n".join(
    [f"v {x} {y} {z}" for x in (-1, 1) for y in (0, 2) for z in (-1, 1)]
    + ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1"]
    + ["vn -1 0 0", "vn 1 0 0", "vn 0 -1 0", "vn 0 1 0", "vn 0 0 -1", "vn 0 0 1"]
    + [
        "f 1/1/1 2/2/1 4/3/1 3/4/1", "f 5/1/2 7/2/2 8/3/2 6/4/2", "f 1/1/3 5/2/3 6/3/3 2/4/3",
        "f 3/1/4 4/2/4 8/3/4 7/4/4", "f 1/1/5 3/2/5 7/3/5 5/4/5", "f 2/1/6 6/2/6 8/3/6 4/4/6",
    ]
) + "\n"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("window")
    # a small synthetic probe: warm sky above, dark ground below (64 x 32 lat-long)
    probe = np.zeros((32, 64, 3), np.float32)
    probe[:16] = (2.0, 1.5, 1.0)
    probe[16:] = (0.1, 0.1, 0.1)
    write_image(d / "dusk.hdr", probe)
    (d / "broken.hdr").write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 4 +X 4\n\x01")
    checker = np.indices((64, 64)).sum(axis=0) // 8 % 2
    write_image(d / "checker.png", (np.stack([checker] * 3, axis=-1) * 255).astype(np.uint8))
    (d / "box.obj").write_text(BOX_OBJ)
    f = str(d)
    steps = [
        {"wait": 3},
        {"wait_jobs": 20},  # the sun split in a worker swaps the lighting: the readout and a.exr see one frame
        {"move": [480, 300]},
        {"wait": 2},
        {"grab_window": f"{f}/window.png"},
        {"screenshot": {"png": f"{f}/a.png", "exr": True}},
        {"wait": 1},
        {"wait_jobs": 20},
        {"report": f"{f}/r0.json"},
        {"drag": {"button": "left", "from": [600, 300], "to": [700, 330], "steps": 6}},
        {"wait": 1},
        {"screenshot": {"png": f"{f}/b.png"}},
        {"wait": 1},
        {"wait_jobs": 20},
        {"report": f"{f}/r1.json"},
        {"drag_item": {"item": "exposure", "dx": -150, "steps": 10}},
        {"wait": 1},
        {"screenshot": {"png": f"{f}/c.png"}},
        {"wait": 1},
        {"wait_jobs": 20},
        {"report": f"{f}/r2.json"},
        {"scroll": {"at": [600, 300], "steps": 3}},
        {"drag": {"button": "right", "from": [600, 300], "to": [640, 280], "steps": 4}},
        {"wait": 1},
        {"report": f"{f}/r3.json"},
        {"key": "R"},
        {"wait": 1},
        {"report": f"{f}/r4.json"},
        {"call": ["open_probe", f"{f}/dusk.hdr"]},
        {"wait": 1},
        {"wait_jobs": 30},
        {"wait": 2},
        {"screenshot": {"png": f"{f}/d.png"}},
        {"wait": 1},
        {"wait_jobs": 20},
        {"call": ["open_probe", f"{f}/broken.hdr"]},
        {"wait": 1},
        {"wait_jobs": 30},
        {"wait": 2},
        {"report": f"{f}/r5.json"},
        {"call": ["lighting.select_probe", "noon"]},
        {"call": ["set_wall_mode", "texture"]},
        {"wait": 2},
        {"screenshot": {"png": f"{f}/e0.png"}},
        {"drop": [f"{f}/checker.png"]},  # dropped on the window: a texture
        {"wait": 1},
        {"wait_jobs": 30},
        {"wait": 2},
        {"screenshot": {"png": f"{f}/e1.png"}},
        {"call": ["run_tool", "diffuse", {"probe": f"{f}/dusk.hdr", "method": "sh", "load_as": "lighting",
                                          "output": ""}]},
        {"wait": 1},
        {"wait_jobs": 30},
        {"wait": 2},
        {"report": f"{f}/r6.json"},
        {"screenshot": {"png": f"{f}/m0.png"}},
        {"call": ["materials.apply_preset", 0, "polished metal (mirror)"]},
        {"wait": 2},
        {"screenshot": {"png": f"{f}/m1.png"}},
        {"call": ["save_scene_as", f"{f}/saved"]},
        {"wait": 1},
        {"wait_jobs": 30},
        {"report": f"{f}/rs.json"},
        {"call": ["open_model", f"{f}/box.obj"]},
        {"wait": 1},
        {"wait_jobs": 60},
        {"wait": 2},
        {"screenshot": {"png": f"{f}/g.png"}},
        {"wait": 1},
        {"wait_jobs": 20},
        {"report": f"{f}/r7.json"},
        {"call": ["lighting.select_probe", "noon"]},
        {"wait": 1},
        {"wait_jobs": 60},
        {"wait": 2},
        {"screenshot": {"png": f"{f}/h.png"}},
        {"wait": 1},
        {"wait_jobs": 20},
        {"report": f"{f}/r8.json"},
    ]
    proc = run_viewer_script(d, steps, SIZE, exposure=0)  # fixed: the slider test reads stops
    reports = [json.loads((d / f"r{i}.json").read_text()) for i in range(9)]
    reports.append(json.loads((d / "rs.json").read_text()))
    return d, reports, proc


def test_default_scene_drawn_and_screenshot_not_blank(run):
    d, reports, _ = run
    a = img(d / "a.png")
    assert a.shape == (SIZE[1], SIZE[0], 3)
    assert a.std() > 10  # not a flat colour
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 200
    assert "screenshot written" in reports[0]["messages"][0][1]


def test_png_is_the_tonemapped_exr(run):
    """The PNG is what the view shows: the EXR's linear frame through the thesis's equation."""
    from relightviewer.render.tonemap import tonemap_reference

    d, reports, _ = run
    hdr = read_image(d / "a.exr")
    assert hdr.shape == (SIZE[1], SIZE[0], 3) and np.isfinite(hdr).all() and hdr.max() > 0
    s = reports[0]["settings"]
    expected = tonemap_reference(hdr, s["exposure"], s["gamma"], s["tonemap"]).astype(float)
    diff = np.abs(img(d / "a.png") - expected)
    assert np.mean(diff <= 1) > 0.99


def test_readout_is_the_hdr_value_under_the_cursor(run):
    d, reports, _ = run
    hdr = read_image(d / "a.exr")
    x, y = reports[0]["cursor"]
    np.testing.assert_allclose(reports[0]["readout"], hdr[int(y), int(x)], rtol=1e-5, atol=1e-7)


def test_panel_drawn_in_the_window(run):
    d, _, _ = run
    window = img(d / "window.png")
    view = img(d / "a.png")
    panel = np.abs(window[40:300, 10:300] - view[40:300, 10:300]).sum(axis=2) > 30
    assert panel.mean() > 0.5  # the panel covers the top-left of the view
    outside = np.abs(window[300:, 500:] - view[300:, 500:]).sum(axis=2) > 30
    assert outside.mean() < 0.01  # and the rest of the window is the 3D view


def test_drag_orbits_the_camera(run):
    d, reports, _ = run
    c0, c1 = reports[0]["camera"], reports[1]["camera"]
    assert c1["azimuth"] < c0["azimuth"] - 10  # dragging right turns the view
    assert c1["elevation"] > c0["elevation"]
    assert c1["distance"] == pytest.approx(c0["distance"])
    assert np.abs(img(d / "b.png") - img(d / "a.png")).mean() > 2


def test_exposure_drag_changes_exposure_and_image(run):
    from relightviewer.gui.state import EXPOSURE_DRAG_SPEED

    d, reports, _ = run
    e = reports[2]["settings"]["exposure"]
    # a 150 px drag to the left: 3 stops down at 0.02 stops per pixel (was 14 stops per 57 px);
    # ImGui starts a drag after its 3 px threshold, hence the tolerance
    assert e == pytest.approx(-150 * EXPOSURE_DRAG_SPEED, abs=0.1)
    assert reports[2]["camera"] == reports[1]["camera"]
    b, c = img(d / "b.png"), img(d / "c.png")
    assert c.mean() < b.mean() - 20  # darker ...
    assert c.std() > 3  # ... but not black


def test_wheel_zooms_right_drag_pans_and_r_resets(run):
    _, reports, _ = run
    c2, c3, c4 = (reports[i]["camera"] for i in (2, 3, 4))
    assert c3["distance"] < c2["distance"]
    assert c3["azimuth"] == pytest.approx(c2["azimuth"])
    assert c3["target"] != c2["target"]
    c0 = reports[0]["camera"]
    assert c4["azimuth"] == pytest.approx(c0["azimuth"]) and c4["distance"] == pytest.approx(c0["distance"])


def test_probe_opened_in_background_and_broken_one_leaves_scene(run):
    d, reports, _ = run
    r5 = reports[5]
    assert "dusk" in r5["probes"]
    assert r5["settings"]["probe"] == "dusk"
    errors = [text for level, text in r5["messages"] if level == "error"]
    assert errors and "broken.hdr" in errors[-1]
    infos = [text for level, text in r5["messages"] if level == "info"]
    assert any("probe 'dusk' loaded" in t for t in infos)
    # the new probe relights the scene
    assert np.abs(img(d / "d.png") - img(d / "a.png")).mean() > 2


def test_part_material_edit_shows_and_saves(run):
    from relightviewer.scene import load_scene

    d, reports, _ = run
    rs = reports[-1]
    assert rs["parts"][0]["type"] == "mirror"
    assert [t for level, t in rs["messages"] if "scene saved to" in t]
    changed = np.abs(img(d / "m1.png") - img(d / "m0.png")).max(axis=2) > 10
    assert changed.mean() > 0.01  # the part turned into a mirror ...
    assert changed[:20].mean() == 0  # ... the sky did not change
    back = load_scene(d / "saved")
    assert back.parts[0].material.type == "mirror" and back.parts[0].name == rs["parts"][0]["name"]
    assert [p.material.type for p in back.parts[1:]] == [p["type"] for p in rs["parts"][1:]]


def test_texture_replaces_the_wall(run):
    d, _, _ = run
    e0, e1 = img(d / "e0.png"), img(d / "e1.png")
    changed = np.abs(e1 - e0).max(axis=2) > 10
    assert changed.mean() > 0.003  # the textured walls changed ...
    assert changed[:20].mean() == 0  # ... not the sky


def test_diffuse_tool_result_lights_the_scene(run):
    _, reports, _ = run
    r6 = reports[6]
    assert r6["settings"]["probe"] == "dusk (diffuse: sh)" and "dusk (diffuse: sh)" in r6["probes"]
    assert not [t for level, t in r6["messages"][-2:] if level == "error"]


def test_model_opened_keeps_probes_and_reframes(run):
    d, reports, _ = run
    r6, r7 = reports[6], reports[7]
    assert [t for level, t in r7["messages"] if "model loaded" in t]
    assert set(r6["probes"]) <= set(r7["probes"])  # the default scene's probes carried over
    assert r7["settings"]["probe"] == r6["settings"]["probe"]
    assert r7["camera"]["distance"] < r6["camera"]["distance"]  # framed on the smaller model
    g = img(d / "g.png")
    assert g.std() > 5


def test_probe_of_the_replaced_scene_still_selectable(run):
    d, reports, _ = run
    if "noon" not in reports[6]["probes"]:
        pytest.skip("the default scene has no probe named 'noon' (the script selects it)")
    r8 = reports[8]
    assert r8["settings"]["probe"] == "noon"
    assert not [t for level, t in r8["messages"] if level == "error"]
    assert np.abs(img(d / "h.png") - img(d / "g.png")).mean() > 1  # relit by another probe
