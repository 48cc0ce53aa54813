"""The Rectify-wall-photo corner picker without a window: image <-> screen mapping under zoom and
pan, corner order, grabbing and dragging, the quad checks, and the state's rectify job."""

from __future__ import annotations

import numpy as np
import pytest
from fakes import FakeBackend

from relightviewer.errors import InputError, OutputError
from relightviewer.gui.corner_picker import GRAB_RADIUS, CornerPicker, preview_rgba8
from relightviewer.gui.state import AppState
from relightviewer.imageio import read_image, write_image
from relightviewer.intrinsic import CORNER_ORDER
from relightviewer.intrinsic.linearize import srgb_to_linear
from relightviewer.intrinsic.rectify import parse_corners, rectify


def _picker(w=200, h=100, **kw):
    img = np.linspace(0, 1, w * h * 3, dtype=np.float32).reshape(h, w, 3)
    return CornerPicker(img, name="wall.png", **kw)


def test_mapping_round_trip_with_zoom_and_pan():
    p = _picker()
    p.set_canvas((50.0, 30.0), (400.0, 300.0))
    p.zoom, p.pan = 2.5, (-20.0, 7.0)
    x, y = np.array([0.0, 13.25, 200.0]), np.array([0.0, 99.5, 100.0])
    sx, sy = p.image_to_screen(x, y)
    np.testing.assert_allclose(sx, 50 - 20 + 2.5 * x)
    np.testing.assert_allclose(sy, 30 + 7 + 2.5 * y)
    bx, by = p.screen_to_image(sx, sy)
    np.testing.assert_allclose(bx, x, atol=1e-12)
    np.testing.assert_allclose(by, y, atol=1e-12)


def test_fit_centres_and_zoom_keeps_the_point_under_the_pointer():
    p = _picker(200, 100)
    p.set_canvas((10.0, 20.0), (400.0, 400.0))
    p.fit()
    assert p.zoom == pytest.approx(2.0)  # the width limits: 400 / 200
    sx0, sy0 = p.image_to_screen(0, 0)
    sx1, sy1 = p.image_to_screen(200, 100)
    assert (sx0, sx1) == pytest.approx((10.0, 410.0))
    assert (sy0 + sy1) / 2 == pytest.approx(20.0 + 200.0)  # centred vertically
    before = p.screen_to_image(123.0, 211.0)
    p.zoom_at(123.0, 211.0, 1.25**3)
    assert p.zoom == pytest.approx(2.0 * 1.25**3)
    np.testing.assert_allclose(p.screen_to_image(123.0, 211.0), before, atol=1e-9)
    p.pan_by(5, -3)
    np.testing.assert_allclose(p.screen_to_image(128.0, 208.0), before, atol=1e-9)
    p.zoom_at(0, 0, 1e-9)  # clamped, never zero
    assert p.zoom > 0
    with pytest.raises(InputError):
        p.zoom_at(0, 0, -1.0)


def test_corners_in_order_drag_undo_reset():
    p = _picker()
    p.set_canvas((0.0, 0.0), (400.0, 200.0))
    p.zoom, p.pan = 2.0, (0.0, 0.0)
    assert p.next_corner() == CORNER_ORDER[0] == "top-left"
    clicks = [(20, 10), (380, 12), (390, 190), (-30, 500)]  # the last one outside: clamped
    for i, (sx, sy) in enumerate(clicks):
        assert p.press(sx, sy) == i
        p.release()
        assert p.next_corner() == (CORNER_ORDER[i + 1] if i < 3 else None)
    assert p.corners == [(10.0, 5.0), (190.0, 6.0), (195.0, 95.0), (0.0, 100.0)]
    # a fifth click far from every corner does nothing; one near a corner grabs it
    assert p.press(200, 100) is None and p.dragging is None
    assert p.press(380 + GRAB_RADIUS / 2, 12) == 1 and p.dragging == 1
    p.drag_to(300, 40)
    p.drag_to(1000, -50)  # clamped to the image
    assert p.corners[1] == (200.0, 0.0)
    p.release()
    p.drag_to(0, 0)  # released: no corner follows the pointer
    assert p.corners[1] == (200.0, 0.0)
    assert p.problem() is None
    text = p.corners_text()
    np.testing.assert_allclose(parse_corners(text), p.corners_array())
    p.undo()
    assert len(p.corners) == 3 and p.corners_text() == "" and "bottom-left" in p.problem()
    with pytest.raises(InputError, match="bottom-left"):
        p.corners_array()
    p.reset()
    assert p.corners == [] and p.next_corner() == "top-left"


def test_quad_problems_and_size():
    p = _picker()
    p.set_corners("10,10,190,10,190,90,10,90")
    assert p.problem() is None
    assert p.output_size() == (180, 80)  # mean edge lengths
    p.set_size(64, 32)
    assert p.output_size() == (64, 32)
    p.set_size(None)
    assert p.output_size() == (180, 80)
    with pytest.raises(InputError):
        p.set_size(0, 5)
    p.set_corners([10, 10, 10, 90, 190, 90, 190, 10])  # anticlockwise (TL, BL, BR, TR)
    assert "anticlockwise" in p.problem()
    p.set_corners([10, 10, 190, 90, 190, 10, 10, 90])  # a bow tie
    assert "convex" in p.problem()


def test_preview_downsamples_and_scales_hdr():
    hdr = np.full((300, 5000, 3), 4.0, np.float32)
    hdr[:150] = 2.0
    hdr[:, :25] = 400.0  # 0.5 % of the pixels, a sun: above the 99th percentile (4.0), clipped
    rgba = preview_rgba8(hdr, hdr=True, max_size=1000)
    assert rgba.shape == (60, 1000, 4) and rgba.dtype == np.uint8
    assert (rgba[..., 3] == 255).all() and (rgba[:, :5, :3] == 255).all() and (rgba[30:, :, :3] == 255).all()
    assert (rgba[:30, 5:, :3] == round(255 * 0.5 ** (1 / 2.2))).all()  # half the white, gamma 2.2
    ldr = preview_rgba8(np.full((4, 4, 3), 0.5, np.float32), hdr=False)
    assert (ldr[..., :3] == 128).all()  # LDR values shown as they are


def _state_with_photo(tmp_path):
    state = AppState(FakeBackend())
    photo = np.zeros((60, 80, 3), np.uint8)
    photo[..., 0] = np.arange(80, dtype=np.uint8)[None, :] * 3
    photo[..., 1] = np.arange(60, dtype=np.uint8)[:, None] * 4
    path = tmp_path / "wall.png"
    write_image(path, photo)
    return state, path, photo


def _finish(state):
    assert state.runner.wait_all(20), "background job did not finish"
    state.poll()


def test_state_opens_photo_and_rectifies_into_wall_slot(tmp_path):
    state, path, photo = _state_with_photo(tmp_path)
    state.open_dialog("rectify")
    state.dialog.fields["path"] = str(path)
    assert state.submit_dialog()
    _finish(state)
    p = state.picker
    assert p is not None and p.name == "wall.png" and p.hdr is False and p.source == path
    np.testing.assert_array_equal(p.preview[..., :3], photo)  # an LDR photo previews as its codes
    with pytest.raises(InputError, match="top-left"):
        state.rectify_window.rectify()
    p.set_corners([20, 10, 60, 10, 60, 50, 20, 50])  # an axis-aligned rectangle: the crop
    p.set_size(40, 40)
    p.save_path = str(tmp_path / "wall_rect.exr")
    state.rectify_window.rectify()
    _finish(state)
    assert state.backend.walls["reflectance"] == ("texture", (40, 40, 3))
    assert state.settings.wall_mode == "reflectance"
    saved = read_image(tmp_path / "wall_rect.exr")  # the sRGB photo decoded, as File > Open texture does
    corners = [20, 10, 60, 10, 60, 50, 20, 50]
    np.testing.assert_allclose(saved, rectify(srgb_to_linear(photo / 255.0), corners, (40, 40)), atol=1e-6)
    np.testing.assert_allclose(saved, srgb_to_linear(photo[10:50, 20:60] / 255.0), rtol=5e-3)
    p.encoding, p.save_path = "none", str(tmp_path / "wall_codes.exr")
    state.rectify_window.rectify()
    _finish(state)
    np.testing.assert_allclose(read_image(tmp_path / "wall_codes.exr"), photo[10:50, 20:60] / 255.0, atol=1e-6)
    p.encoding = "gamma"
    with pytest.raises(InputError, match="encoding"):
        state.rectify_window.rectify()
    p.encoding = "srgb"
    assert "rectified to 40x40" in state.messages[-1].text
    # never over the photo itself; nothing to do without a slot or a file
    p.save_path = str(path)
    with pytest.raises(OutputError):
        state.rectify_window.rectify()
    p.save_path, p.load_as = "", "none"
    with pytest.raises(InputError, match="file to save"):
        state.rectify_window.rectify()
    p.load_as = "texture"
    state.rectify_window.rectify()
    _finish(state)
    assert state.settings.wall_mode == "texture"
    report = state.snapshot()["picker"]
    assert report["corners"] == [[20.0, 10.0], [60.0, 10.0], [60.0, 50.0], [20.0, 50.0]]
    state.rectify_window.close()
    assert state.picker is None


def test_corners_go_to_the_reflectance_tool_and_its_inputs_are_kept(tmp_path):
    state, path, _ = _state_with_photo(tmp_path)
    state.rectify_window.open_file(path)
    _finish(state)
    state.picker.set_corners([20, 10, 60, 10, 60, 50, 20, 50])
    dialog = state.rectify_window.to_reflectance_tool()
    assert dialog.kind == "tool:reflectance"
    assert dialog.fields["corners"] == "20,10,60,10,60,50,20,50" and dialog.fields["size"] == "40x40"
    # the computed reflectance map (photos' frame) can be opened in the picker
    with pytest.raises(InputError, match="no reflectance map"):
        state.rectify_window.open_reflectance()
    state.rectify_window.last_reflectance = np.ones((30, 20, 3), np.float32)
    state.close_dialog()
    state.open_dialog("rectify")
    state.dialog.fields["source"] = "reflectance map"
    assert state.submit_dialog()
    _finish(state)
    assert state.picker.preview.shape == (30, 20, 4)  # made in the worker
    assert state.picker.name == "reflectance map" and state.picker.hdr and state.picker.source is None
    # a missing photo keeps the dialog open with the message
    state.open_dialog("rectify")
    state.dialog.fields["path"] = str(tmp_path / "nope.png")
    assert not state.submit_dialog() and "nope.png" in state.dialog.error


def test_reflectance_tool_result_opens_in_the_picker(tmp_path):
    """The reflectance tool's map in the photos' frame is kept, so the picker can rectify it."""
    from fakes import clipped_wall, tool_available

    tool_available("reflectance")
    clipped_wall(tmp_path)
    state = AppState(FakeBackend())
    state.open_dialog("tool:reflectance")
    state.dialog.fields.update(images=str(tmp_path / "wall_*.png"), linearize="none",
                               corners="0,0,40,0,40,32,0,32", size="20x16")  # fmt: skip
    assert state.submit_dialog()
    _finish(state)
    assert state.backend.walls["reflectance"] == ("texture", (16, 20, 3))  # rectified
    assert state.rectify_window.last_reflectance.shape == (32, 40, 3)  # the photos' frame
    state.rectify_window.open_reflectance()
    _finish(state)
    assert state.picker.width == 40 and state.picker.height == 32
    # the dialog opens again with the inputs last used
    assert state.open_dialog("tool:reflectance").fields["size"] == "20x16"
