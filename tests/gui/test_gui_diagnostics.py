"""Exposure diagnostics: the luminance histogram (numpy), the tone mappers' clipping points, the
false-colour EV view read back from the GPU, and the ImPlot window and response curve drawn by the
project's ImGui renderer (EGL, in a child process like the other GL GUI tests)."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
from fakes import FakeBackend, finish, tool_available
from gl_script import run_gl_script

from relightviewer.gui.diagnostics import SAMPLE_INTERVAL, diagnostics_of, luminance_histogram
from relightviewer.gui.state import AppState
from relightviewer.render.settings import TONEMAPS
from relightviewer.render.tonemap import clip_luminance, tonemap_reference


def _grey(values) -> np.ndarray:
    return np.repeat(np.asarray(values, np.float64)[:, None], 3, axis=1)


def test_histogram_counts_of_a_known_frame():
    # 3 pixels at 2^-2.9, 5 at 2^0.6, 2 at 2^4.1 (inside bins, not on edges), 4 without light, one NaN
    lum = [2.0**-2.9] * 3 + [2.0**0.6] * 5 + [2.0**4.1] * 2 + [0.0] * 4 + [np.nan]
    frame = _grey(lum).reshape(5, 3, 3)
    frame[0, 0] = (2.0**-2.9 / 0.2126, 0.0, 0.0)  # a red pixel of the same luminance
    h = luminance_histogram(frame, bins_per_stop=2, black=2.0**-2, white=2.0**4)
    assert h.edges[0] == -3 and h.edges[-1] == 5 and np.allclose(np.diff(h.edges), 0.5)
    assert h.counts.sum() == 10 and h.zero == 4 and h.total == 14  # the NaN is left out
    assert h.counts[h.edges[:-1].tolist().index(-3.0)] == 3
    assert h.counts[h.edges[:-1].tolist().index(0.5)] == 5
    assert h.counts[h.edges[:-1].tolist().index(4.0)] == 2
    assert h.black == -2 and h.white == 4
    assert h.at_black == pytest.approx((3 + 4) / 14) and h.at_white == pytest.approx(2 / 14)
    np.testing.assert_allclose(h.centres[:2], [-2.75, -2.25])
    # a black frame: no bins with pixels, every pixel at black
    dark = luminance_histogram(np.zeros((2, 2, 3)), black=1e-6)
    assert dark.counts.sum() == 0 and dark.zero == 4 and dark.at_black == 1.0 and dark.at_white == 0.0
    # a huge range is clamped to the span, the extremes land in the end bins
    wide = luminance_histogram(_grey([2.0**-100, 2.0**100]).reshape(1, 2, 3))
    assert wide.edges[0] == -40 and wide.edges[-1] == 40 and wide.counts[0] == 1 and wide.counts[-1] == 1
    with pytest.raises(ValueError, match="bins_per_stop"):
        luminance_histogram(frame, bins_per_stop=0)


@pytest.mark.parametrize("op", TONEMAPS)
@pytest.mark.parametrize("exposure, gamma", [(0.0, 2.2), (-3.0, 1.0), (5.0, 2.6)])
def test_clip_points_are_where_a_grey_pixel_turns_black_and_white(op, exposure, gamma):
    black, white = clip_luminance(exposure, gamma, op)
    step = 2.0 ** (1 / 64)

    def code(lum):
        return int(tonemap_reference(_grey([lum]), exposure, gamma, op).min())

    if op == "ev":  # the false colour's own black and white bands: +-6.5 stops from mid-grey
        assert black == pytest.approx(0.18 * 2.0 ** (-6.5 - exposure))
        assert white == pytest.approx(0.18 * 2.0 ** (6.5 - exposure))
        assert code(black / 1.01) == 0 and tonemap_reference(_grey([white * 1.01]), exposure, gamma, op).min() == 255
        return
    assert code(black) == 0 and code(black * step) > 0
    if white is None:  # AgX at gamma 1 tops out at 254: never white
        assert op == "agx" and code(2.0 ** (60 - exposure)) < 255
        return
    assert code(white) == 255 and code(white / step) < 255
    if op == "gamma":  # the thesis's equation: exactly (0.5/255)^g and (254.5/255)^g, over 2^E
        assert black <= (0.5 / 255) ** gamma * 2.0**-exposure < black * step
        assert white / step < (254.5 / 255) ** gamma * 2.0**-exposure <= white


def test_the_panel_samples_the_frame_and_toggles_the_false_colour(monkeypatch):
    backend = FakeBackend()
    state = AppState(backend)
    frame = _grey([0.5] * 6 + [8.0] * 2).reshape(2, 4, 3).astype(np.float32)
    monkeypatch.setattr(backend, "read_hdr", lambda: frame)
    d = diagnostics_of(state)
    assert diagnostics_of(state) is d and diagnostics_of(AppState(FakeBackend())) is not d
    state.set_tonemap("aces")
    assert d.sample(state, now=100.0)
    h = d.histogram
    assert h.total == 8 and h.counts.sum() == 8 and h.counts.max() == 6
    assert h.white == pytest.approx(np.log2(clip_luminance(0.0, 2.2, "aces")[1]))
    assert h.at_white == pytest.approx(2 / 8)  # 8.0 is past ACES's white (6.4) at 0 stops
    assert not d.sample(state, now=100.0 + SAMPLE_INTERVAL / 2)  # not twice within the interval
    state.set_exposure(-2.0)
    assert d.sample(state, now=100.0 + SAMPLE_INTERVAL)
    assert d.histogram.at_white == 0.0  # two stops down nothing clips
    d.set_false_colour(state, True)
    assert state.settings.tonemap == "ev"
    d.set_false_colour(state, True)  # again: still the false colour, and aces is remembered
    d.set_false_colour(state, False)
    assert state.settings.tonemap == "aces"


def test_a_merge_keeps_its_response_curve_for_the_plot(tmp_path):
    tool_available("merge")
    from relightviewer.hdr.synthetic import make_stack, write_stack

    radiance = np.exp(np.random.default_rng(3).uniform(-3, 2, size=(16, 24, 3)))
    write_stack(tmp_path, make_stack(radiance, [1 / 64, 1 / 16, 1 / 4, 1, 4], shot_noise=0, read_noise=0))
    state = AppState(FakeBackend())
    assert state.tools.last_response is None
    state.tools.run("merge", {"images": str(tmp_path / "*.png"), "times": str(tmp_path / "image_list.txt"),
                              "method": "debevec1997", "load_as": "wall:radiance", "output": ""})  # fmt: skip
    finish(state, timeout=30)
    name, curve = state.tools.last_response
    assert name == "Merge exposures" and curve.method == "debevec1997" and curve.g.shape == (256, 3)
    assert np.all(np.diff(curve.g[5:250], axis=0) > 0)  # a camera's response rises with the code


SCRIPT = textwrap.dedent(
    r"""
    import json, sys
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from gl_script import egl_context, imgui_headless, panel_frames
    from fakes import FakeBackend
    from relightviewer.gui import diagnostics
    from relightviewer.gui.state import AppState
    from relightviewer.hdr.response import ResponseCurve
    from relightviewer.render import RenderSettings
    from relightviewer.render.view import SceneView

    ctx = egl_context()
    out = {}

    # the false colour on the GPU: grey pixels 0.18 * 2^k after exposure, k = -8 ... 8
    view = SceneView(ctx, sh_window=None)
    stops = np.arange(-8, 9)
    for exposure in (0.0, 2.0):
        hdr = np.repeat((0.18 * 2.0 ** (stops - exposure))[:, None], 3, axis=1).reshape(1, -1, 3)
        got = view.renderer.tonemap_image(hdr.astype(np.float32), RenderSettings(tonemap="ev", exposure=exposure))
        out[f"ev{exposure:g}"] = got[0].tolist()
    view.release()

    W, H = 1024, 700
    fbo = ctx.simple_framebuffer((W, H))
    renderer, io = imgui_headless(ctx, W, H)
    backend = FakeBackend()
    frame_hdr = np.repeat(np.geomspace(1e-3, 50.0, 64 * 32)[:, None], 3, axis=1).reshape(32, 64, 3).astype(np.float32)
    backend.read_hdr = lambda: frame_hdr
    state = AppState(backend)
    frame, click = panel_frames(fbo, renderer, io, state)
    d = diagnostics.diagnostics_of(state)
    frame()
    out["closed_rects"] = sorted(k for k in state.ui_rects if k.startswith(("diagnostics", "response")))
    d.open = True
    img = frame(); img = frame()
    x0, y0, x1, y1 = (int(v) for v in state.ui_rects["diagnostics_histogram"])
    wx0, wy0, wx1, wy1 = state.ui_rects["diagnostics_window"]
    out["plot_in_window"] = bool(wx0 <= x0 and x1 <= wx1 and wy0 <= y0 and y1 <= wy1)
    plot = img[y0:y1, x0:x1].astype(int)
    out["plot_size"] = [x1 - x0, y1 - y0]
    # ImPlot's bars: a saturated colour (not the grey of the frame and text) over much of the plot
    out["plot_coloured"] = float(((plot.max(axis=2) - plot.min(axis=2)) > 60).mean())
    out["histogram_total"] = d.histogram.total
    x0, y0, x1, y1 = state.ui_rects["diagnostics_false_colour"]
    click(x0 + 8, (y0 + y1) / 2)
    out["after_click"] = state.settings.tonemap
    click(x0 + 8, (y0 + y1) / 2)
    out["after_second_click"] = state.settings.tonemap
    # the Merge exposures dialog plots the last merge's response curve
    z = np.arange(256.0)
    g = np.log(np.clip(z, 1, None) / 128.0)[:, None] * np.array([1.0, 1.1, 0.9])
    state.tools.last_response = ("stack (merged)", ResponseCurve(z, g))
    d.open = False
    state.open_dialog("tool:merge")
    img = frame(); img = frame()
    x0, y0, x1, y1 = (int(v) for v in state.ui_rects["response_plot"])
    curve = img[y0:y1, x0:x1].astype(int)
    out["response_in_dialog"] = [x1 - x0, y1 - y0]
    line = (curve.max(axis=2) - curve.min(axis=2)) > 80  # the R, G, B lines (the frame and text are grey)
    out["response_line_columns"] = float(line.any(axis=0).mean())  # they span the plot, not just its key
    dx0, dy0, dx1, dy1 = state.ui_rects["dialog"]
    out["response_inside_dialog"] = bool(dx0 <= x0 and x1 <= dx1 and dy0 <= y0 and y1 <= dy1)
    renderer.shutdown()
    print(json.dumps(out))
    """
)


@pytest.mark.gl
@pytest.mark.slow  # a GL child process (3-6 s on the VM)
def test_false_colour_on_the_gpu_and_the_window_drawn():
    out = run_gl_script(SCRIPT)
    expected = {-8: (0, 0, 0), -7: (0, 0, 0), -6: (128, 0, 255), -3: (0, 159, 255), 0: (0, 255, 64),
                2: (128, 255, 0), 6: (255, 0, 0), 7: (255, 255, 255), 8: (255, 255, 255)}  # fmt: skip
    for exposure in ("ev0", "ev2"):  # the same colours: the stops are counted after exposure
        got = {k: out[exposure][k + 8] for k in range(-8, 9)}
        for k, rgb in expected.items():
            assert np.abs(np.subtract(got[k], rgb)).max() <= 1, (exposure, k, got[k], rgb)
        hues = [tuple(got[k]) for k in range(-6, 7)]
        assert len(set(hues)) == 13  # one colour per stop
    assert out["closed_rects"] == []  # nothing drawn while the window is closed
    assert out["plot_size"][0] > 300 and out["plot_size"][1] >= 160
    assert out["plot_coloured"] > 0.1
    assert out["plot_in_window"]
    assert out["histogram_total"] == 64 * 32
    assert out["after_click"] == "ev" and out["after_second_click"] == "gamma"
    assert out["response_in_dialog"][0] > 300 and out["response_inside_dialog"]
    assert out["response_line_columns"] > 0.7  # the curves, fitted to the plot
