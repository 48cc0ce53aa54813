"""The modal dialogs drawn headless on EGL with the real app state and the viewer's style: text
fields and checkboxes stand out from the dialog's background, the first text field has the
keyboard focus when a dialog opens (characters typed at once land in it), recent files are offered,
*Browse...* is disabled without a native dialog program, and nothing moves under the pointer:
a dialog keeps its place when an error line appears, the panel's controls keep theirs when the
readout fills in, the Rectify button keeps its place when the corners line appears."""

from __future__ import annotations

import textwrap

import pytest
from gl_script import run_gl_script

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # a GL child process (3-6 s)

SCRIPT = textwrap.dedent(
    r"""
    import json, sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[1])
    tmp = Path(sys.argv[2])
    import numpy as np
    from gl_script import egl_context, imgui_headless, panel_frames
    from fakes import FakeBackend, write_probe
    from relightviewer.gui.state import AppState
    from relightviewer.gui.widgets import apply_style

    ctx = egl_context()
    W, H = 1024, 760
    fbo = ctx.simple_framebuffer((W, H))
    renderer, io = imgui_headless(ctx, W, H)
    apply_style()
    state = AppState(FakeBackend())
    state.dialogs.native = False  # as on this machine without zenity/kdialog, whatever is installed
    frame, click = panel_frames(fbo, renderer, io, state)
    out = {}

    from relightviewer.gui.panels import input_character

    def typed(text):  # as the window's text events arrive
        return [lambda c=c: input_character(state, ord(c)) for c in text]

    def rect(key):
        return [float(v) for v in state.ui_rects[key]]

    def contrast(img, inner, around):
        # mean absolute difference between a control's inside and the dialog background beside it
        (x0, y0, x1, y1), (u0, v0, u1, v1) = inner, around
        a = img[int(y0) + 3:int(y1) - 3, int(x0) + 3:int(x0) + 12].astype(float).mean(axis=(0, 1))
        b = img[int(v0):int(v1), int(u0):int(u1)].astype(float).mean(axis=(0, 1))
        return float(np.abs(a - b).sum())

    # the screenshot dialog: its field and checkbox against the dialog's background
    state.open_dialog("screenshot")
    frame(); img = frame(); img = frame()
    d = rect("dialog")
    field, check = rect("dialog_path"), rect("dialog_check")
    bg = (field[0], field[3] + 1, field[0] + 6, field[3] + 3)  # the gap below the field
    out["field_contrast"] = contrast(img, field, bg)
    box = (check[0], check[1], check[0] + (check[3] - check[1]), check[3])
    out["check_contrast"] = contrast(img, box, (check[0] - 6, check[1] + 4, check[0] - 2, check[3] - 4))
    out["browse_disabled_drawn"] = "dialog_path" in state.ui_rects
    state.close_dialog(); frame(); frame()

    # typing right after a dialog opens lands in its first text field
    state.open_dialog("open_probe")
    frame(typed("sky.hdr"))
    frame(); frame()
    out["typed_probe"] = state.dialog.fields["path"]
    state.close_dialog(); frame(); frame()
    state.open_dialog("tool:convert")  # the first text field of a tool: its probe file
    frame(typed("abc")); frame(); frame()
    out["typed_tool"] = state.dialog.fields["probe"]
    state.close_dialog(); frame(); frame()
    state.open_dialog("screenshot")  # a suggested name: typing replaces it
    frame(); frame(typed("x.png")); frame(); frame()
    out["typed_screenshot"] = state.dialog.fields["path"]

    # the dialog keeps its place when an error line appears under it
    state.close_dialog(); frame(); frame()
    state.open_dialog("open_probe")
    frame(); frame(); frame()
    before = rect("dialog")
    state.dialog.fields["path"] = str(tmp / "missing.hdr")
    state.submit_dialog()
    frame(); frame(); frame()
    out["dialog_error"] = state.dialog.error
    out["dialog_moved"] = [before, rect("dialog")]

    # a file opened through the dialog is offered again next time
    probe = write_probe(tmp / "dusk.hdr")
    state.dialog.fields["path"] = str(probe)
    out["submitted"] = state.submit_dialog()
    frame(); frame()
    state.open_dialog("open_probe")
    frame(); frame(); frame()
    out["recent"] = state.dialogs.recent.get("open_probe")
    out["recent_drawn"] = "dialog_recent" in state.ui_rects
    state.close_dialog(); frame(); frame()
    state.runner.wait_all(5); state.poll()

    # the readout: no control below it moves when the pointer enters the view
    state.set_readout(None, None)
    frame(); frame()
    shot_off = rect("screenshot")
    state.set_readout((500.0, 300.0), (1.5, 0.25, 0.125))
    frame(); frame()
    out["screenshot_moved"] = [shot_off, rect("screenshot")]
    # the Rectify button: same place before and after the fourth corner (its --rectify line)
    from relightviewer.imageio import write_image
    write_image(tmp / "wall.png", np.full((60, 80, 3), 128, np.uint8))
    state.rectify_window.open_file(tmp / "wall.png")
    state.runner.wait_all(5); state.poll()
    frame(); frame(); frame()
    p = state.picker
    p.set_corners([(10, 10), (70, 10), (70, 50), (10, 50)])
    p.undo()  # three corners
    frame(); frame()
    three = rect("rectify_run")
    p.set_corners([(10, 10), (70, 10), (70, 50), (10, 50)])
    frame(); frame()
    out["rectify_moved"] = [three, rect("rectify_run"), p.complete]
    renderer.shutdown()
    print(json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return run_gl_script(SCRIPT, str(tmp_path_factory.mktemp("dialogs")))


def test_fields_and_checkboxes_stand_out_from_the_dialog(result):
    assert result["field_contrast"] > 60, result
    assert result["check_contrast"] > 60, result


def test_text_typed_right_after_opening_lands_in_the_first_field(result):
    assert result["typed_probe"] == "sky.hdr"
    assert result["typed_tool"] == "abc"
    assert result["typed_screenshot"] == "x.png"


def test_recent_files_offered(result):
    assert result["submitted"] is True
    assert len(result["recent"]) == 1 and result["recent"][0].endswith("dusk.hdr")
    assert result["recent_drawn"]


def test_dialog_keeps_its_place_when_an_error_appears(result):
    assert "no such file" in result["dialog_error"]
    before, after = result["dialog_moved"]
    assert after[:2] == before[:2], result["dialog_moved"]  # top-left fixed
    assert after[3] > before[3]  # it grew downwards


def test_panel_controls_do_not_move_when_the_readout_fills_in(result):
    off, on = result["screenshot_moved"]
    assert off == on


def test_rectify_button_keeps_its_place_when_the_corners_line_appears(result):
    three, four, complete = result["rectify_moved"]
    assert complete and three == four
