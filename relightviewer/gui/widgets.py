"""Small ImGui helpers shared by the viewer's panels: item rectangles, guarded calls, combos."""

from __future__ import annotations

from imgui_bundle import imgui

from relightviewer.errors import RelightError

__all__ = ["record", "guard", "combo", "PANEL_WIDTH", "ERROR", "INFO", "DIM"]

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
