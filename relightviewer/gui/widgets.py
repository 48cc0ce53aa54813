"""Small ImGui helpers shared by the viewer's panels: item rectangles, guarded calls, combos."""

from __future__ import annotations

from imgui_bundle import imgui

from relightviewer.errors import RelightError

__all__ = ["record", "guard", "combo", "apply_style", "PANEL_WIDTH", "ERROR", "INFO", "DIM"]

PANEL_WIDTH = 330
ERROR = imgui.ImVec4(1.0, 0.45, 0.4, 1.0)
INFO = imgui.ImVec4(0.7, 0.9, 0.7, 1.0)
DIM = imgui.ImVec4(0.65, 0.65, 0.65, 1.0)


def record(state, key: str, framed: bool = True) -> None:
    """Store the last item's rectangle in ``state.ui_rects`` (the test-script hook clicks it);
    ``framed``: only its frame (sliders, combos), not the label."""
    lo, hi = imgui.get_item_rect_min(), imgui.get_item_rect_max()
    x1 = min(hi.x, lo.x + imgui.calc_item_width()) if framed else hi.x
    state.ui_rects[key] = (lo.x, lo.y, x1, hi.y)


def guard(state, fn, *args) -> None:
    """Run a state method; a user error becomes a panel message (the scene stays as it was)."""
    try:
        fn(*args)
    except RelightError as exc:
        state.error(str(exc))


def combo(label: str, current, values, labels=None):
    """A combo box over ``values`` (shown through ``labels``); ``(changed, value)``."""
    names = [str(labels.get(v, v) if labels else v) for v in values]
    index = list(values).index(current) if current in values else 0
    changed, index = imgui.combo(label, index, names)
    return changed, values[index]


def apply_style() -> None:
    """ImGui's dark style with opaque, bordered fields: text fields, checkboxes and combos stand
    out from the panel and from a modal dialog's background (the stock translucent blue frames
    almost vanish on the dimmed popup)."""
    imgui.style_colors_dark()
    style = imgui.get_style()
    style.frame_border_size = 1.0
    colours = {
        imgui.Col_.frame_bg: (0.20, 0.25, 0.33, 1.0),
        imgui.Col_.frame_bg_hovered: (0.27, 0.34, 0.45, 1.0),
        imgui.Col_.frame_bg_active: (0.32, 0.40, 0.54, 1.0),
        imgui.Col_.border: (0.50, 0.55, 0.65, 0.65),
        imgui.Col_.check_mark: (0.45, 0.78, 1.0, 1.0),
        imgui.Col_.popup_bg: (0.10, 0.10, 0.12, 1.0),
        imgui.Col_.modal_window_dim_bg: (0.0, 0.0, 0.0, 0.45),
    }
    for col, rgba in colours.items():
        style.set_color_(col, imgui.ImVec4(*rgba))
