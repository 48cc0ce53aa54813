"""The lighting part of the viewer's panel (ImGui): probe switch, sun shadows, blend, time of day.

Functions of :class:`relightviewer.gui.state.AppState` that draw widgets and call its
:class:`~relightviewer.gui.lighting_controls.LightingControls` (``state.lighting``); no logic
beyond layout.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from imgui_bundle import imgui

from relightviewer.gui.lighting_controls import BLEND_PROBE
from relightviewer.gui.place_panel import draw_clock_controls
from relightviewer.gui.settings import set_render_value
from relightviewer.gui.widgets import DIM as _DIM
from relightviewer.gui.widgets import PANEL_WIDTH
from relightviewer.gui.widgets import combo as _combo
from relightviewer.gui.widgets import guard as _guard
from relightviewer.gui.widgets import record as _record
from relightviewer.render.settings import BACKGROUND_RANGES

if TYPE_CHECKING:
    from relightviewer.gui.state import AppState

__all__ = ["draw_probe_switch", "draw_sun_shadows", "draw_diffuse_model", "draw_lighting_mix",
           "draw_background_controls"]

#: The background/environment sliders: (RenderSettings field, label, format, logarithmic, tooltip).
_BACKGROUND_SLIDERS = (
    ("background_strength", "background strength", "%.2f", True, "linear factor on the background shown "
     "(not on the light the model receives)"),
    ("background_blur", "background blur", "%.2f", False, "blur the background: the probe's glossy prefiltered "
     "level of this roughness (its mip chain without levels); the sun spreads into a glow of the same energy"),
    ("background_opacity", "background opacity", "%.2f", False, "alpha of the background in saved screenshots "
     "(PNG): 0 cuts the model out; the view shows the colour as drawn"),
    ("env_strength", "environment strength", "%.2f", True, "linear factor on the environment's light on the "
     "model (diffuse and reflections); the probe's split-off sun keeps its strength"),
)


def draw_probe_switch(state: AppState) -> None:
    """The probe switch: every probe of the session, the blend and the time of day."""
    lighting = state.lighting
    if lighting.probes:
        changed, value = _combo("probe", state.settings.probe, lighting.probes)
        _record(state, "probe")
        if changed:
            _guard(state, lighting.select_probe, value)
    else:
        imgui.text_colored(_DIM, "no probe loaded (File > Open probe)")


def draw_sun_shadows(state: AppState) -> None:
    """The "sun shadows" checkbox: the probe's sun as a directional light with a shadow map;
    disabled (with the reason as its tooltip) while the current probe has no detected sun."""
    on = bool(state.settings.sun_shadows)
    available = state.lighting.sun_available()
    imgui.begin_disabled(available is not True and not on)
    changed, value = imgui.checkbox("sun shadows", on)
    imgui.end_disabled()
    _record(state, "sun_shadows", framed=False)
    if available is False:
        imgui.set_item_tooltip(f"no sun detected in probe {state.settings.probe!r} (an overcast sky): "
                               "nothing casts a sharp shadow")  # fmt: skip
    elif available is None:
        imgui.set_item_tooltip("looking for the probe's sun ...")
    else:
        imgui.set_item_tooltip("the probe's sun as a directional light with a shadow map "
                               "(its energy taken out of the probe, counted once)")  # fmt: skip
    if changed:
        _guard(state, state.lighting.set_sun_shadows, value)
    draw_diffuse_model(state)


def draw_diffuse_model(state: AppState) -> None:
    """One dim line, always drawn (the controls below never move): how the last frame's diffuse
    light was modelled and its error against exact irradiance; the full sentence as tooltip."""
    short, full = state.lighting.model_lines()
    imgui.text_colored(_DIM, f"light: {short}" if short else " ")
    if full:
        imgui.set_item_tooltip(full)


def draw_lighting_mix(state: AppState) -> None:
    """Blend two probes with a weight; the time-of-day slider over the scene's timed probes."""
    if not imgui.collapsing_header("Blend / time of day"):
        _record(state, "mix_header", framed=False)
        return
    _record(state, "mix_header", framed=False)
    lighting = state.lighting
    sources = lighting.source_probes()
    if len(sources) >= 2:
        a, b, w = lighting.blend or (sources[0], sources[-1] if sources[-1] != sources[0] else sources[1], 0.5)
        changed_a, a = _combo("blend A", a, sources)
        _record(state, "blend_a")
        changed_b, b = _combo("blend B", b, sources)
        _record(state, "blend_b")
        changed_w, w = imgui.slider_float("weight of B", float(w), 0.0, 1.0, "%.2f")
        _record(state, "blend_weight")
        if changed_a or changed_b or changed_w:
            _guard(state, lighting.set_blend, a, b, float(min(max(w, 0.0), 1.0)))
        if lighting.blend is not None and state.settings.probe != BLEND_PROBE:
            if imgui.small_button("show blend"):
                _guard(state, lighting.set_blend, *lighting.blend)
    else:
        imgui.text_colored(_DIM, "open a second probe to blend two")
    span = lighting.time_range()
    if span is None:
        imgui.text_colored(_DIM, "no probes with capture times here")
        return
    if not draw_clock_controls(state):  # the slider in clock time at a place, when one is chosen
        hour = lighting.hour if lighting.hour is not None else (span[0] + span[1]) / 2
        changed, hour = imgui.slider_float("time of day", float(hour), span[0], span[1], "%.2f h")
        _record(state, "time_of_day")
        imgui.set_item_tooltip("local solar time of the scene's probes")
        if changed:
            _guard(state, lighting.set_hour, hour)
    if lighting.day_info:
        imgui.push_text_wrap_pos(imgui.get_cursor_pos_x() + PANEL_WIDTH - 30)
        imgui.text_colored(_DIM, lighting.day_info)
        imgui.pop_text_wrap_pos()


def draw_background_controls(state: AppState) -> None:
    """Background strength, blur and opacity, and the environment's strength on the model
    (:data:`relightviewer.render.settings.BACKGROUND_RANGES`); strengths on a logarithmic
    scale, Ctrl+click to type a value.  In a section closed at first (the panel stays short)."""
    opened = imgui.collapsing_header("Background / environment strength")
    _record(state, "background_header", framed=False)
    if not opened:
        return
    for name, label, fmt, log, tip in _BACKGROUND_SLIDERS:
        lo, hi = BACKGROUND_RANGES[name]
        flags = imgui.SliderFlags_.always_clamp | (imgui.SliderFlags_.logarithmic if log else 0)
        changed, value = imgui.slider_float(label, float(getattr(state.settings, name)), lo, min(hi, 8.0) if log
                                            else hi, fmt, flags)  # fmt: skip
        _record(state, name)
        imgui.set_item_tooltip(tip)
        if changed:
            _guard(state, set_render_value, state, name, value)
