"""The "clock time at a place" controls of the time-of-day section (ImGui; logic in :mod:`.place_controls`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from imgui_bundle import imgui

from relightviewer.gui.widgets import guard as _guard
from relightviewer.gui.widgets import record as _record
from relightviewer.lighting.clock import format_clock

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["draw_clock_controls"]

#: The place's number fields: (Place field, label, format, tooltip).
_FIELDS = (
    ("latitude", "latitude", "%.3f", "degrees, north positive"),
    ("longitude", "longitude", "%.3f", "degrees, east positive"),
    ("utc_offset", "UTC offset", "%.2f", "hours of the clock ahead of UTC (e.g. -7 for PDT, 1 for CET)"),
    ("north", "north bearing", "%.1f", "compass bearing of the probes' -Z axis (their default view), degrees"),
)


def draw_clock_controls(state: AppState) -> bool:
    """A checkbox for clock time at a place; when on, the place's fields and the clock-time slider
    (drawn here, returns True: the solar-time slider is not drawn)."""
    place = state.lighting.place
    changed, on = imgui.checkbox("clock time at a place", place.active)
    _record(state, "clock_at_place", framed=False)
    imgui.set_item_tooltip("run the time of day by the clock at a place and date: the probes at its solar time "
                           "(NREL SPA), the sun where SPA puts it")  # fmt: skip
    if changed:
        _guard(state, place.use, on)
    if not place.active:
        return False
    p = place.chosen
    for name, label, fmt, tip in _FIELDS:
        edited, value = imgui.input_float(label, float(getattr(p, name)), 0.0, 0.0, fmt,
                                          imgui.InputTextFlags_.enter_returns_true)  # fmt: skip
        _record(state, f"clock_{name}")
        imgui.set_item_tooltip(tip + " (Enter applies)")
        if edited:
            _guard(state, lambda n=name, v=value: place.set_place(**{n: v}))
    edited, text = imgui.input_text("date", p.date.isoformat(), imgui.InputTextFlags_.enter_returns_true)
    _record(state, "clock_date")
    imgui.set_item_tooltip("YYYY-MM-DD (Enter applies)")
    if edited:
        _guard(state, lambda t=text: place.set_place(date=t))
    span = place.clock_range()
    if span is None:
        return True
    clock = place.clock if place.clock is not None else (span[0] + span[1]) / 2
    moved, clock = imgui.slider_float("clock time", float(clock), span[0], span[1], format_clock(clock))
    _record(state, "clock_time")
    imgui.set_item_tooltip("local clock time at the place (the day's probes span this range)")
    if moved:
        _guard(state, place.set_clock, clock)
    return True
