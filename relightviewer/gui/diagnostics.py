"""Exposure diagnostics (ImPlot): the HDR frame's luminance histogram with the tone mapper's
clipping marks, the false-colour EV view, and the response curve of the last merge.

ImPlot ships with imgui-bundle and draws through ImGui's draw lists, so the project's own
renderer (:mod:`relightviewer.gui.imgui_renderer`) draws it like any window; its context is
created on first use, after ImGui's.

:func:`luminance_histogram` is plain numpy (tested without GL).  :func:`draw` is the window
(Tools > Exposure diagnostics); each viewer state has one :class:`Diagnostics`
(:func:`diagnostics_of`), which samples the last frame at most twice a second while the window
is open (a read-back of the HDR frame, every k-th pixel: the distribution is not averaged
away as in a mip level).  :func:`draw_response_curve` plots the curve the last Merge exposures
run recovered (``ToolControls.last_response``), in the Merge dialog and in the window.
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass

import numpy as np
from imgui_bundle import imgui, implot

from relightviewer.errors import RelightError
from relightviewer.gui.widgets import DIM, record
from relightviewer.render.tonemap import EV_STOPS, LUMINANCE, clip_luminance, false_colour

__all__ = ["Histogram", "luminance_histogram", "Diagnostics", "diagnostics_of", "draw", "draw_menu_item",
           "draw_response_curve", "SAMPLE_INTERVAL", "MAX_PIXELS"]

#: Seconds between two samples of the frame while the window is open.
SAMPLE_INTERVAL = 0.5
#: At most this many pixels go into the histogram (every k-th pixel of the frame in both axes).
MAX_PIXELS = 1 << 16
#: The histogram's widest range, log2 luminance (values beyond land in the end bins).
SPAN = (-40.0, 40.0)


@dataclass
class Histogram:
    """A luminance histogram in log2 bins.

    edges : (n + 1,) float64, log2 luminance (stops) of the bin edges, ``1 / bins_per_stop`` apart
    counts : (n,) int64, pixels per bin (luminance > 0)
    zero : pixels with luminance <= 0 (no light: not in any bin)
    total : pixels counted (finite ones; ``zero`` included)
    black, white : log2 luminance of the tone mapper's clipping points (code 0 below, 255 from),
    or None; ``at_black`` / ``at_white``: the share of ``total`` pixels clipped there
    """

    edges: np.ndarray
    counts: np.ndarray
    zero: int
    total: int
    black: float | None = None
    white: float | None = None
    at_black: float = 0.0
    at_white: float = 0.0

    @property
    def centres(self) -> np.ndarray:
        return 0.5 * (self.edges[:-1] + self.edges[1:])


def luminance_histogram(hdr: np.ndarray, bins_per_stop: int = 4, black: float | None = None,
                        white: float | None = None) -> Histogram:  # fmt: skip
    """The histogram of Rec. 709 luminance of ``hdr`` ``(..., 3)`` in log2 bins.

    The bins cover the frame's range (whole stops, within :data:`SPAN`); ``black`` / ``white``
    are linear luminances (:func:`relightviewer.render.tonemap.clip_luminance`): the pixels at
    or below ``black`` and at or above ``white`` are counted as clipped (a pixel without light is
    clipped black whenever there is a black point).  Non-finite pixels are left out.
    """
    if bins_per_stop < 1:
        raise ValueError(f"bins_per_stop must be >= 1, got {bins_per_stop}")
    hdr = np.asarray(hdr)
    if hdr.shape[-1] != 3:
        raise ValueError(f"hdr must be (..., 3), got {hdr.shape}")
    y = (hdr.reshape(-1, 3).astype(np.float32, copy=False) @ LUMINANCE.astype(np.float32)).astype(np.float64)
    y = y[np.isfinite(y)]
    lit = y[y > 0]
    zero = int(y.size - lit.size)
    log = np.log2(lit)
    lo, hi = (math.floor(log.min()), math.floor(log.max()) + 1) if lit.size else (-1, 1)
    lo, hi = max(lo, SPAN[0]), min(max(hi, lo + 1), SPAN[1])
    n = int(round((hi - lo) * bins_per_stop))
    index = np.clip(np.floor((log - lo) * bins_per_stop).astype(np.int64), 0, n - 1)
    counts = np.bincount(index, minlength=n).astype(np.int64)
    total = max(int(y.size), 1)
    at_black = (zero + int(np.count_nonzero(lit <= black))) / total if black is not None else 0.0
    at_white = int(np.count_nonzero(lit >= white)) / total if white is not None else 0.0
    return Histogram(lo + np.arange(n + 1) / bins_per_stop, counts, zero, int(y.size),
                     math.log2(black) if black else None, math.log2(white) if white else None,
                     at_black, at_white)  # fmt: skip


class Diagnostics:
    """The window's state for one viewer: open or not, the last histogram, the tone mapper to go
    back to when the false colour is turned off."""

    def __init__(self) -> None:
        self.open = False
        self.histogram: Histogram | None = None
        self.previous_tonemap = "gamma"
        self._sampled = -math.inf
        self._clip_key = None
        self._clip = (None, None)

    def clip_points(self, settings) -> tuple[float | None, float | None]:
        key = (settings.exposure, settings.gamma, settings.tonemap)
        if key != self._clip_key:
            self._clip_key, self._clip = key, clip_luminance(*key)
        return self._clip

    def sample(self, state, now: float | None = None) -> bool:
        """Histogram of the last frame drawn, at most every :data:`SAMPLE_INTERVAL` seconds;
        whether it sampled.  Before the first frame (nothing to read) it keeps the last one."""
        now = time.monotonic() if now is None else now
        if now - self._sampled < SAMPLE_INTERVAL:
            return False
        self._sampled = now
        try:
            hdr = state.backend.read_hdr()
        except RelightError:
            return False
        step = max(1, math.ceil(math.sqrt(hdr.shape[0] * hdr.shape[1] / MAX_PIXELS)))
        black, white = self.clip_points(state.settings)
        self.histogram = luminance_histogram(hdr[::step, ::step], black=black, white=white)
        return True

    def set_false_colour(self, state, on: bool) -> None:
        """Show the false-colour EV view (``on``) or go back to the tone mapper shown before."""
        current = state.settings.tonemap
        if on and current != "ev":
            self.previous_tonemap = current
            state.set_tonemap("ev")
        elif not on and current == "ev":
            state.set_tonemap(self.previous_tonemap if self.previous_tonemap != "ev" else "gamma")


_PANELS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def diagnostics_of(state) -> Diagnostics:
    """The :class:`Diagnostics` of a viewer state (made on first use)."""
    d = _PANELS.get(state)
    if d is None:
        d = _PANELS[state] = Diagnostics()
    return d


def _line(colour, weight: float):
    """An ImPlot item spec: a line of ``colour`` (RGBA) and ``weight`` pixels."""
    spec = implot.Spec()
    spec.line_color = imgui.ImVec4(*colour)
    spec.line_weight = weight
    return spec


def _implot() -> None:
    if implot.get_current_context() is None:
        implot.create_context()


def draw_menu_item(state) -> None:
    """The menu entry that opens and closes the window."""
    d = diagnostics_of(state)
    if imgui.menu_item("Exposure diagnostics", "", d.open)[0]:
        d.open = not d.open
    imgui.set_item_tooltip("luminance histogram with clipping marks, false-colour EV view, response curve")


def draw(state) -> None:
    """The Exposure diagnostics window, when open (call every frame inside the ImGui frame)."""
    d = diagnostics_of(state)
    if not d.open:
        return
    d.sample(state)
    _implot()
    viewport = imgui.get_main_viewport()
    imgui.set_next_window_pos(imgui.ImVec2(viewport.pos.x + viewport.size.x - 440, viewport.pos.y + 40),
                              imgui.Cond_.first_use_ever)  # fmt: skip
    imgui.set_next_window_size(imgui.ImVec2(420, 0), imgui.Cond_.first_use_ever)
    expanded, d.open = imgui.begin("Exposure diagnostics", True)
    if expanded:
        _draw_contents(state, d)
    pos, size = imgui.get_window_pos(), imgui.get_window_size()
    state.ui_rects["diagnostics_window"] = (pos.x, pos.y, pos.x + size.x, pos.y + size.y)
    imgui.end()


def _draw_contents(state, d: Diagnostics) -> None:
    changed, on = imgui.checkbox("false colour (EV stops from mid-grey)", state.settings.tonemap == "ev")
    record(state, "diagnostics_false_colour", framed=False)
    if changed:
        try:
            d.set_false_colour(state, on)
        except RelightError as exc:
            state.error(str(exc))
    _draw_false_colour_scale()
    h = d.histogram
    imgui.separator_text("Luminance of the HDR frame")
    if h is None:
        imgui.text_colored(DIM, "no frame yet")
        return
    if implot.begin_plot("##luminance", imgui.ImVec2(-1, 170)):
        implot.setup_axes("log2 luminance (stops)", "pixels")
        marks = [m for m in (h.black, h.white) if m is not None]  # the clipping points stay in view
        x0 = min([float(h.edges[0]), *(m - 0.5 for m in marks)])
        x1 = max([float(h.edges[-1]), *(m + 0.5 for m in marks)])
        implot.setup_axes_limits(x0, x1, 0.0, float(max(h.counts.max(), 1)) * 1.05, imgui.Cond_.always)
        implot.plot_bars("pixels", h.centres, h.counts.astype(np.float64), float(h.edges[1] - h.edges[0]))
        for label, at, colour in (("black (code 0)", h.black, (0.3, 0.5, 1.0, 1.0)),
                                  ("white (code 255)", h.white, (1.0, 0.3, 0.3, 1.0))):  # fmt: skip
            if at is not None:
                implot.plot_inf_lines(label, np.array([at], np.float64), _line(colour, 2.0))
        implot.end_plot()
    record(state, "diagnostics_histogram", framed=False)
    imgui.text(f"{100 * h.at_black:.1f} % at black, {100 * h.at_white:.1f} % at white "
               f"({state.settings.tonemap}, {state.settings.exposure:+.2f} stops)")  # fmt: skip
    imgui.text_colored(DIM, f"{h.total} pixels sampled, {h.zero} without light")
    if imgui.collapsing_header("Response curve (last merge)"):
        draw_response_curve(state)


def _draw_false_colour_scale() -> None:
    """One chip per stop, -6 ... +6, in the false colour's own colours (and black, white)."""
    stops = np.arange(-EV_STOPS - 1, EV_STOPS + 2)
    colours = false_colour(np.repeat((0.18 * 2.0 ** stops)[:, None], 3, axis=1))
    for k, (stop, rgb) in enumerate(zip(stops, colours, strict=True)):
        if k:
            imgui.same_line(0, 2)
        label = "<" if stop < -EV_STOPS else ">" if stop > EV_STOPS else f"{stop:+d}" if stop else "0"
        imgui.color_button(f"{label}##ev{stop}", imgui.ImVec4(*rgb, 1.0), imgui.ColorEditFlags_.no_tooltip,
                           imgui.ImVec2(24, 16))  # fmt: skip
        imgui.set_item_tooltip(f"{label} stops from mid-grey" if abs(stop) <= EV_STOPS
                               else "crushed (black)" if stop < 0 else "blown (white)")  # fmt: skip


def draw_response_curve(state) -> None:
    """The camera response the last Merge exposures run recovered: code ``Z`` against
    ``g(Z) = ln exposure`` per channel (Debevec & Malik 1997, Fig. 2)."""
    last = getattr(state.tools, "last_response", None)
    if last is None:
        imgui.text_colored(DIM, "no response curve yet: Merge exposures recovers one from a bracket")
        return
    name, curve = last
    _implot()
    imgui.text(f"{name}: {curve.method}, {curve.n_codes} codes")
    if implot.begin_plot("##response", imgui.ImVec2(-1, 170)):
        implot.setup_axes("ln exposure g(Z)", "pixel code Z")
        g_lo, g_hi = float(curve.g.min()), float(curve.g.max())
        pad = 0.03 * max(g_hi - g_lo, 1e-6)
        implot.setup_axes_limits(g_lo - pad, g_hi + pad, float(curve.z[0]), float(curve.z[-1]), imgui.Cond_.always)
        for c, (label, colour) in enumerate((("R", (1.0, 0.35, 0.3, 1.0)), ("G", (0.3, 0.9, 0.3, 1.0)),
                                             ("B", (0.35, 0.55, 1.0, 1.0)))):  # fmt: skip
            implot.plot_line(label, np.ascontiguousarray(curve.g[:, c]), np.ascontiguousarray(curve.z),
                             _line(colour, 1.5))
        implot.end_plot()
    record(state, "response_plot", framed=False)
