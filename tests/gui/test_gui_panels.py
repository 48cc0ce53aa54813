"""The panels drawn headless on EGL with the real app state: every control, dialog and menu
draws, and clicking the menu bar opens the File and Tools menus and their dialogs."""

from __future__ import annotations

import textwrap

import pytest
from gl_script import run_gl_script

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # a GL child process per module (3-10 s)

SCRIPT = textwrap.dedent(
    r"""
    import json, sys, threading
    sys.path.insert(0, sys.argv[1])
    from gl_script import egl_context, imgui_headless, panel_frames
    from fakes import FakeBackend
    from relightviewer.gui.state import AppState

    ctx = egl_context()
    W, H = 1024, 700
    fbo = ctx.simple_framebuffer((W, H))
    renderer, io = imgui_headless(ctx, W, H)
    state = AppState(FakeBackend())
    out = {"drawn": {}}

    frame, click3 = panel_frames(fbo, renderer, io, state)

    def click(x, y):
        click3(x, y)
        frame()

    # a running job (progress bar + cancel), a readout and messages
    gate = threading.Event()
    def slow(progress):
        while not gate.wait(0.01):
            progress(0.4, "working")
    job = state.runner.submit("Slow tool", slow)
    state.set_readout((10.0, 20.0), (1.5, 0.25, 0.125))
    state.error("sky.hdr: not a probe")
    state.info("model loaded")
    img = frame(); img = frame()
    out["panel_lit"] = float((img[30:400, 8:300].max(axis=2) > 20).mean())
    out["rects"] = sorted(state.ui_rects)
    out["progress_drawn"] = "cancel_job0" in state.ui_rects
    x0, y0, x1, y1 = state.ui_rects["cancel_job0"]
    click((x0 + x1) / 2, (y0 + y1) / 2)
    out["cancel_clicked"] = job.cancel_requested
    job.wait(5)
    out["job_state"] = job.state
    state.poll()
    frame()
    centre = img[H // 2 - 40 : H // 2 + 40, W // 2 - 100 : W // 2 + 100]
    out["centre_without_dialog"] = float((centre.max(axis=2) > 20).mean())

    # open the blend / time-of-day section and click along the weight slider
    x0, y0, x1, y1 = state.ui_rects["mix_header"]
    click(x0 + 20, (y0 + y1) / 2)
    out["mix_rects"] = sorted(k for k in state.ui_rects if k.startswith(("blend", "time")))
    x0, y0, x1, y1 = state.ui_rects["blend_weight"]
    click(x0 + 0.25 * (x1 - x0), (y0 + y1) / 2)
    out["blend_after_click"] = list(state.lighting.blend) if state.lighting.blend else None
    # clock time at a place: tick it, click the middle of its slider (the day loads once), untick
    x0, y0, x1, y1 = state.ui_rects["clock_at_place"]
    click(x0 + 8, (y0 + y1) / 2)
    out["clock_rects"] = sorted(k for k in state.ui_rects if k.startswith("clock"))
    x0, y0, x1, y1 = state.ui_rects["clock_time"]
    click(x0 + 0.3 * (x1 - x0), (y0 + y1) / 2)
    state.runner.wait_all(10); state.poll(); frame()
    out["clock_after_click"] = state.lighting.place.snapshot()
    x0, y0, x1, y1 = state.ui_rects["clock_at_place"]
    click(x0 + 8, (y0 + y1) / 2)
    out["clock_off"] = state.lighting.place.active
    x0, y0, x1, y1 = state.ui_rects["mix_header"]
    click(x0 + 20, (y0 + y1) / 2)  # close it again: the sections below move back up

    # open the per-part materials section; pick the glass part with its combo; drag its ior slider
    x0, y0, x1, y1 = state.ui_rects["parts_header"]
    click(x0 + 20, (y0 + y1) / 2)
    out["parts_rects"] = sorted(k for k in state.ui_rects if k.startswith("part"))
    state.materials.select_part(1)
    frame(); frame()
    out["glass_rects"] = sorted(k for k in state.ui_rects if k.startswith("part_"))
    x0, y0, x1, y1 = state.ui_rects["part_ior"]
    click(x0 + 0.75 * (x1 - x0), (y0 + y1) / 2)
    out["glass_ior"] = state.materials.parts()[1][1].ior
    out["wall_after_click"] = state.materials.parts()[0][1].type

    for kind in ("open_probe", "open_model", "open_texture", "screenshot", "save_scene", "tool:merge",
                 "tool:convert", "tool:diffuse", "tool:reflectance", "tool:stitch", "rectify"):
        state.open_dialog(kind)
        a = frame(); a = frame()
        centre = a[H // 2 - 40 : H // 2 + 40, W // 2 - 100 : W // 2 + 100]
        out["drawn"][kind] = float((centre.max(axis=2) > 20).mean())
        state.close_dialog()
        frame(); frame()

    # click "File" in the menu bar, then "Open probe..." in the menu
    click(18, 8)
    x_file_item = 40
    click(x_file_item, 8 + 19)
    out["dialog_after_file_click"] = state.dialog.kind if state.dialog else None
    state.close_dialog(); frame(); frame()
    # Tools menu is right of File
    click(60, 8)
    click(90, 8 + 19)
    out["dialog_after_tools_click"] = state.dialog.kind if state.dialog else None

    # the sun-shadows checkbox: disabled for a sky without a sun; the session's own sun look-up
    # (run here on the main thread, the window runs it in a worker) decides
    import numpy as np
    light = state.backend.lighting
    sunny = np.full((32, 64, 3), 0.2, np.float32)
    sunny[8, 20] = 5e4
    light.set_probe("sunny", sunny, select=False)
    light.set_probe("overcast", np.full((32, 64, 3), 0.2, np.float32), select=False)
    for name in ("sunny", "overcast"):
        light.set_sun_split(light.prepare_sun_split(name))
    out["sun_known"] = [light.sun_status("sunny"), light.sun_status("overcast")]
    state.close_dialog()  # the Tools dialog above is modal
    state.settings.probe = "overcast"
    frame(); frame()
    out["sun_rect"] = "sun_shadows" in state.ui_rects
    x0, y0, x1, y1 = state.ui_rects["sun_shadows"]
    click(x0 + 8, (y0 + y1) / 2)
    out["shadows_overcast_click"] = state.settings.sun_shadows
    state.settings.probe = "sunny"
    frame(); frame()
    x0, y0, x1, y1 = state.ui_rects["sun_shadows"]
    click(x0 + 8, (y0 + y1) / 2)
    out["shadows_noon_click"] = state.settings.sun_shadows
    # the auto exposure button asks the window for the next frame's exposure
    x0, y0, x1, y1 = state.ui_rects["auto_exposure"]
    click((x0 + x1) / 2, (y0 + y1) / 2)
    out["auto_pending"] = state.auto_exposure_pending
    gate.set()
    state.runner.wait_all(5)
    renderer.shutdown()
    print(json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def result():
    return run_gl_script(SCRIPT)


def test_panel_controls_drawn(result):
    assert result["panel_lit"] > 0.8
    for key in ("exposure", "gamma", "probe", "env_rotation", "wall", "reset_camera", "screenshot"):
        assert key in result["rects"]


def test_every_dialog_draws(result):
    assert result["centre_without_dialog"] == 0.0
    assert len(result["drawn"]) == 11
    for kind, lit in result["drawn"].items():
        assert lit > 0.25, kind  # the modal dialog covers the centre of the window


def test_part_material_controls(result):
    assert {"part", "part_type", "part_preset", "part_albedo"} <= set(result["parts_rects"])
    # the glass part shows its own parameters: albedo, ior, tint (no f0 or roughness)
    assert {"part_albedo", "part_ior", "part_tint"} <= set(result["glass_rects"])
    assert "part_roughness" not in result["glass_rects"] and "part_f0" not in result["glass_rects"]
    assert 2.0 < result["glass_ior"] < 2.8  # 75 % along the 1 … 3 slider
    assert result["wall_after_click"] == "diffuse"


def test_blend_and_time_controls(result):
    assert {"blend_a", "blend_b", "blend_weight", "time_of_day"} <= set(result["mix_rects"])
    a, b, w = result["blend_after_click"]
    assert (a, b) == ("noon", "overcast") and 0.15 < w < 0.35


def test_clock_time_at_a_place_controls(result):
    """The panel drives the clock-time slider: the checkbox shows the place's fields and the
    slider, a click lights the day at that clock time (probes at SPA's solar time)."""
    assert {"clock_at_place", "clock_latitude", "clock_longitude", "clock_utc_offset", "clock_north", "clock_date",
            "clock_time"} <= set(result["clock_rects"])  # fmt: skip
    snap = result["clock_after_click"]
    assert snap["active"] and snap["place"]["latitude"] == 36.99
    # 30 % along the slider of the probes' 12-15 h solar time as clock time (12:15-15:15 at UTC-8, 122 W)
    assert 12.9 < snap["clock"] < 13.4 and abs(snap["info"]["solar"] - (snap["clock"] - 0.25)) < 0.05
    assert result["clock_off"] is False


def test_sun_shadows_checkbox_and_auto_button(result):
    assert result["sun_rect"]
    assert result["sun_known"] == [True, False]
    assert result["shadows_overcast_click"] is False  # disabled: no sun in that sky
    assert result["shadows_noon_click"] is True
    assert result["auto_pending"] is True


def test_menu_bar_opens_dialogs(result):
    assert result["dialog_after_file_click"] == "open_probe"
    assert result["dialog_after_tools_click"] == "tool:merge"


def test_cancel_button_cancels_job(result):
    assert result["progress_drawn"]
    assert result["cancel_clicked"] and result["job_state"] == "cancelled"
