"""The project's ImGui renderer, headless on EGL: the panel is drawn into an offscreen framebuffer.

Runs in a subprocess so the EGL context never meets a GLX window in the same process
(DESIGN.md, "Headless GL facts").
"""

from __future__ import annotations

import textwrap

import pytest
from gl_script import run_gl_script

pytestmark = pytest.mark.gl

SCRIPT = textwrap.dedent(
    r"""
    import json, sys
    import numpy as np
    from imgui_bundle import imgui
    sys.path.insert(0, sys.argv[1])
    from gl_script import egl_context, imgui_headless

    ctx = egl_context()
    W, H = 480, 360
    fbo = ctx.simple_framebuffer((W, H))
    fbo.use()
    r, io = imgui_headless(ctx, W, H)

    # A user texture shown through imgui.image (pure red 8x8).
    red = ctx.texture((8, 8), 4, data=bytes([255, 0, 0, 255]) * 64)
    ref = r.register_texture(red)
    out = {}

    def frame(clicks=None, text_scale=1.0):
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 1.0)
        if clicks:
            io.add_mouse_pos_event(*clicks[0])
            io.add_mouse_button_event(0, clicks[1])
        imgui.new_frame()
        imgui.set_next_window_pos(imgui.ImVec2(10, 10))
        imgui.set_next_window_size(imgui.ImVec2(300, 260))
        imgui.begin("Panel")
        imgui.text("exposure and gamma")
        changed, out["v"] = imgui.slider_float("exposure", out.get("v", 0.0), -10.0, 10.0)
        lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
        # the item rectangle includes the label; the slider frame is calc_item_width() wide
        out["rect"] = (lo.x, lo.y, lo.x + imgui.calc_item_width(), hi.y)
        imgui.button("reset camera")
        imgui.image(ref, imgui.ImVec2(40, 40))
        lo = imgui.get_item_rect_min()
        out["image_at"] = (lo.x + 20, lo.y + 20)
        imgui.end()
        # Bigger text later makes ImGui 1.92 bake new glyphs: a texture *update* request.
        imgui.set_next_window_pos(imgui.ImVec2(320, 10))
        imgui.begin("Big")
        imgui.push_font(None, 13.0 * text_scale * 3)
        imgui.text("HDR 1.234e+05")
        imgui.pop_font()
        imgui.end()
        imgui.render()
        r.render(imgui.get_draw_data())
        return np.frombuffer(fbo.read(components=3), np.uint8).reshape(H, W, 3)[::-1]

    a = frame()
    a = frame()
    inside = a[10:270, 10:310]
    outside = a[300:, :300]
    x, y = out["image_at"]
    # Click in the slider at 75 % of its width: the value follows (input reaches ImGui).
    x0, y0, x1, y1 = out["rect"]
    frame(((x0 + 0.75 * (x1 - x0), (y0 + y1) / 2), True))
    frame(((x0 + 0.75 * (x1 - x0), (y0 + y1) / 2), False))
    b = frame(text_scale=2.0)
    b = frame(text_scale=2.0)
    stats = dict(r.stats)
    r.shutdown()
    print(json.dumps({
        "panel_lit": float((inside.max(axis=2) > 20).mean()),
        "panel_colours": int(len(np.unique(inside.reshape(-1, 3), axis=0))),
        "outside_max": int(outside.max()),
        "image_pixel": a[int(y), int(x)].tolist(),
        "slider_value": out["v"],
        "changed_pixels": float((np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 0).mean()),
        "stats": stats,
    }))
    """
)


@pytest.fixture(scope="module")
def result():
    return run_gl_script(SCRIPT)


def test_panel_pixels_drawn(result):
    # The window background, title bar, text and slider cover the panel's rectangle ...
    assert result["panel_lit"] > 0.9
    assert result["panel_colours"] > 10  # text is anti-aliased: many distinct colours
    # ... and nothing is drawn where no window is.
    assert result["outside_max"] == 0


def test_user_texture_through_imgui_image(result):
    r, g, b = result["image_pixel"]
    assert r > 240 and g < 15 and b < 15


def test_mouse_input_drives_slider(result):
    # 75 % along a [-10, 10] slider (minus the grab padding) is about +5.
    assert 3.5 < result["slider_value"] < 6.5


def test_texture_protocol_create_and_update(result):
    stats = result["stats"]
    assert stats["created"] >= 1  # the font atlas
    assert stats["updated"] + stats["created"] >= 2  # new glyph sizes baked on demand
    assert stats["draw_calls"] > 0
    assert result["changed_pixels"] > 0.01
