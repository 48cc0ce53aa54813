"""The Rectify-wall-photo window drawn headless on EGL: the image shows as a texture, clicks on
it place the four corners where the pointer is (through the zoomed view), a drag moves one,
the quad is drawn over the image, the wheel zooms, and Rectify loads the wall texture."""

from __future__ import annotations

import textwrap

import pytest
from gl_script import run_gl_script

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # a GL child process per module (3-10 s)

SCRIPT = textwrap.dedent(
    r"""
    import json, sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from gl_script import egl_context, imgui_headless, panel_frames
    from fakes import FakeBackend
    from relightviewer.gui.corner_picker import CornerPicker
    from relightviewer.gui.picker_texture import PickerTexture
    from relightviewer.gui.state import AppState

    ctx = egl_context()
    W, H = 1200, 760
    fbo = ctx.simple_framebuffer((W, H))
    renderer, io = imgui_headless(ctx, W, H)
    texture = PickerTexture(ctx, renderer)
    state = AppState(FakeBackend())
    out = {}

    frame, click = panel_frames(fbo, renderer, io, state, before=lambda: texture.sync(state.picker))

    # an LDR photo: left half pure red, right half pure blue (0..1 codes, shown as they are)
    photo = np.zeros((300, 400, 3), np.float32)
    photo[:, :200, 0] = 1.0
    photo[:, 200:, 2] = 1.0
    state.rectify_window.show(CornerPicker(photo, name="wall.png", hdr=False))
    frame(); img = frame()
    p = state.picker
    cx0, cy0, cx1, cy1 = state.ui_rects["rectify_canvas"]
    out["canvas"] = [cx0, cy0, cx1, cy1]
    out["zoom_fit"] = p.zoom
    # the image fills the canvas as fitted: red left of its centre, blue right of it
    sx, sy = p.image_to_screen(100.0, 150.0)
    out["left_px"] = img[int(sy), int(sx)].tolist()
    sx, sy = p.image_to_screen(300.0, 150.0)
    out["right_px"] = img[int(sy), int(sx)].tolist()
    # click the four corners of an inner rectangle (image points) through the view mapping
    targets = [(100.0, 50.0), (300.0, 50.0), (300.0, 250.0), (100.0, 250.0)]
    for x, y in targets:
        sx, sy = p.image_to_screen(x, y)
        click(float(sx), float(sy))
    out["corners"] = [list(c) for c in p.corners]
    out["problem"] = p.problem()
    img = frame()
    # the quad's top edge is drawn (yellow: red and green high, blue low) between TL and TR
    sx, sy = p.image_to_screen(200.0, 50.0)
    band = img[int(sy) - 2 : int(sy) + 3, int(sx) - 3 : int(sx) + 3].reshape(-1, 3)
    out["edge_yellow"] = bool(((band[:, 0] > 200) & (band[:, 1] > 150) & (band[:, 2] < 120)).any())
    # drag the bottom-right corner 20 image pixels left
    sx, sy = p.image_to_screen(300.0, 250.0)
    ex, ey = p.image_to_screen(280.0, 250.0)
    frame([lambda: io.add_mouse_pos_event(float(sx), float(sy))])
    frame([lambda: io.add_mouse_button_event(0, True)])
    for k in range(1, 5):
        frame([lambda k=k: io.add_mouse_pos_event(float(sx + (ex - sx) * k / 4), float(sy))])
    frame([lambda: io.add_mouse_button_event(0, False)])
    out["dragged"] = list(p.corners[2])
    # the wheel zooms about the pointer
    mx, my = (cx0 + cx1) / 2, (cy0 + cy1) / 2
    before = [float(v) for v in p.screen_to_image(mx, my)]
    frame([lambda: io.add_mouse_pos_event(mx, my)])
    frame([lambda: io.add_mouse_wheel_event(0.0, 2.0)])
    frame()
    out["zoom_after_wheel"] = p.zoom
    out["fixed_point"] = [before, [float(v) for v in p.screen_to_image(mx, my)]]
    # Rectify: the job rectifies to the automatic size and loads the wall reflectance slot
    x0, y0, x1, y1 = state.ui_rects["rectify_run"]
    click((x0 + x1) / 2, (y0 + y1) / 2)
    state.runner.wait_all(20)
    state.poll()
    out["wall"] = [state.backend.walls.get("reflectance", [None, None])[0],
                   list(state.backend.walls.get("reflectance", [None, [0]])[1])]
    out["messages"] = [m.text for m in state.messages]
    out["uploads"] = texture.uploads
    # the close box: the picker and its texture go
    state.rectify_window.close()
    frame()
    out["texture_after_close"] = texture.texture is not None
    renderer.shutdown()
    print(json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def result():
    return run_gl_script(SCRIPT)


def test_image_drawn_as_texture(result):
    assert result["zoom_fit"] > 0.5  # the 400x300 photo fitted into the canvas
    r, g, b = result["left_px"]
    assert r > 200 and g < 40 and b < 40
    r, g, b = result["right_px"]
    assert b > 200 and r < 40 and g < 40
    assert result["uploads"] == 1  # once per image opened, not per frame
    assert result["texture_after_close"] is False


def test_clicks_place_corners_in_order_and_quad_is_drawn(result):
    expected = [[100, 50], [300, 50], [300, 250], [100, 250]]
    for got, want in zip(result["corners"], expected, strict=True):
        assert got == pytest.approx(want, abs=1.0 / result["zoom_fit"] + 1e-6)  # one screen pixel
    assert result["problem"] is None
    assert result["edge_yellow"]


def test_drag_and_wheel(result):
    x, y = result["dragged"]
    assert x == pytest.approx(280, abs=2.0) and y == pytest.approx(result["corners"][2][1], abs=1e-6)
    assert result["zoom_after_wheel"] == pytest.approx(result["zoom_fit"] * 1.25**2, rel=1e-6)
    before, after = result["fixed_point"]
    assert after == pytest.approx(before, abs=1e-6)


def test_rectify_button_loads_wall_texture(result):
    kind, shape = result["wall"]
    assert kind == "texture" and shape[2] == 3
    assert shape[1] == pytest.approx(190, abs=2) and shape[0] == pytest.approx(200, abs=2)  # mean edges
    assert any("rectified to" in m for m in result["messages"])
