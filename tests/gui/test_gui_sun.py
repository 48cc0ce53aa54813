"""Sun shadows, the time of day and the probe blend through the renderer's sun light and GPU
mix, on EGL: the checkbox's sun look-up runs in a worker (the main thread never splits a probe),
toggling shadows changes the picture and back, time-of-day steps convert and upload nothing,
a GPU blend is the blend of the frames."""

from __future__ import annotations

import textwrap

import pytest
from gl_script import run_gl_script

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # a GL child process per module (3-10 s)

SCRIPT = textwrap.dedent(
    r"""
    import json, sys, time
    import numpy as np
    from relightviewer.errors import InputError
    sys.path.insert(0, sys.argv[1])
    from gl_script import egl_context
    ctx = egl_context()
    import threading
    import relightviewer.lighting.session as session_module
    from relightviewer.gui.backend import RendererBackend
    from relightviewer.gui.state import BLEND_PROBE, TIME_PROBE, AppState

    conversions = {"n": 0}
    def counted(fn):
        def wrapper(*a, **k):
            conversions["n"] += 1
            return fn(*a, **k)
        return wrapper
    for fname in ("probe_to_cube", "probe_irradiance_sh", "split_probe_sun"):  # every conversion
        setattr(session_module, fname, counted(getattr(session_module, fname)))

    out = {}
    backend = RendererBackend(ctx)
    r = backend.renderer
    main_splits = {"n": 0}
    split = backend.lighting.prepare_sun_split
    def watched(*a, **k):  # sun splits on the main thread (there must be none)
        main_splits["n"] += threading.current_thread() is threading.main_thread()
        return split(*a, **k)
    backend.lighting.prepare_sun_split = watched
    state = AppState(backend, camera=backend.framed_camera())
    W, H = 320, 180
    fbo = ctx.simple_framebuffer((W, H))

    def settle():
        for _ in range(4):
            state.poll()
            state.runner.wait_all(30)
        state.poll()

    def frame():
        state.poll()
        backend.render(state.camera, state.settings, W, H, fbo)
        return backend.read_hdr().astype(np.float64)

    out["probe"] = state.settings.probe
    out["sun_before"] = state.lighting.sun_available()
    out["sun_jobs"] = [j.name for j in state.jobs] or [j.name for j in state.runner.poll()]
    state.lighting.poll()
    out["sun_jobs"] += [j.name for j in state.jobs]
    settle()
    out["sun_noon"] = state.lighting.sun_available()
    out["shadows_by_default"] = state.settings.sun_shadows
    state.lighting.set_sun_shadows(False)
    off = frame()
    state.lighting.set_sun_shadows(True)
    on = frame()
    out["lit_on"] = dict(r.last_lighting)
    rel = np.abs(on - off).max(axis=2) / (off.max(axis=2) + 1e-9)
    out["changed"] = float((rel > 0.05).mean())
    out["darker"] = float((on.sum(axis=2) < 0.6 * off.sum(axis=2)).mean())
    out["brighter"] = float((on.sum(axis=2) > 1.4 * off.sum(axis=2)).mean())
    out["splits_on_main"] = main_splits["n"]
    state.lighting.set_sun_shadows(False)
    again = frame()
    out["off_again"] = float(np.abs(again - off).max() / off.max())

    # overcast: no sun -> the checkbox's call refuses
    state.lighting.select_probe("overcast")
    settle()
    frame()
    settle()
    out["sun_overcast"] = state.lighting.sun_available()
    try:
        state.lighting.set_sun_shadows(True)
        out["overcast_refused"] = None
    except InputError as exc:
        out["overcast_refused"] = str(exc)

    # time of day with sun shadows: the day uploaded once, then each step is a uniform update
    state.lighting.select_probe("noon")
    settle()
    frame()
    state.lighting.set_sun_shadows(True)
    state.lighting.set_hour(9.0)
    settle()
    first = frame()
    out["tod_probe"] = state.settings.probe
    out["tod_lit"] = dict(r.last_lighting)
    uploads, conv = r.stats["probe_uploads"], conversions["n"]
    steps, ms, frames = [], [], [first]
    for hour in (10.5, 12.0, 13.25, 15.75):
        t = time.perf_counter()
        job = state.lighting.set_hour(hour)
        ms.append(1e3 * (time.perf_counter() - t))
        steps.append([job is not None, len(state.jobs), state.lighting.hour_shown])
        frames.append(frame())
    out["tod_steps"] = steps
    out["tod_step_ms"] = max(ms)
    out["tod_uploads"] = r.stats["probe_uploads"] - uploads
    out["tod_conversions"] = conversions["n"] - conv
    out["tod_frames_differ"] = min(float(np.abs(a - b).mean()) for a, b in zip(frames, frames[1:]))
    out["tod_lit_last"] = dict(r.last_lighting)
    out["probe_switch"] = backend.lighting.probe_names()

    # GPU blend: the frame of a 50 % blend is the mean of the frames (shadows off: linear).  The
    # model's occlusion scales the diffuse light by a ratio to the SH (exact at no and at full
    # occlusion, not linear in the light between): the blend itself is checked without it.
    state.lighting.set_sun_shadows(False)
    state.settings.occlusion = False
    state.lighting.select_probe("noon")
    settle()
    a = frame()
    state.lighting.select_probe("overcast")
    settle()
    b = frame()
    state.lighting.set_blend("noon", "overcast", 0.5)
    settle()
    m = frame()
    out["blend_probe"] = state.settings.probe
    out["blend_lit"] = dict(r.last_lighting)
    out["blend_linearity"] = float(np.abs(m - (a + b) / 2).max() / m.max())
    uploads, conv = r.stats["probe_uploads"], conversions["n"]
    for w in (0.2, 0.7, 0.9):
        state.lighting.set_blend("noon", "overcast", w)
        frame()
    out["blend_uploads"] = r.stats["probe_uploads"] - uploads
    out["blend_conversions"] = conversions["n"] - conv
    settle()
    out["sun_blend"] = state.lighting.sun_available()
    state.lighting.set_sun_shadows(True)
    frame()
    out["blend_shadow_lit"] = dict(r.last_lighting)
    out["splits_on_main_end"] = main_splits["n"]
    out["splits"] = backend.lighting.stats["sun_splits"]
    out["errors"] = [m.text for m in state.messages if m.level == "error"]
    print(json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def result():
    out = run_gl_script(SCRIPT, timeout=240)
    if not out.get("lit_on"):
        pytest.fail(f"no frame info: {out}")
    return out


def test_sun_is_looked_for_in_a_worker(result):
    assert result["probe"] == "noon" and result["sun_before"] is None
    assert "Find the sun in noon" in result["sun_jobs"]
    assert result["sun_noon"] is True
    assert result["splits_on_main"] == 0 and result["splits_on_main_end"] == 0  # never on the main thread
    assert result["splits"] >= 2  # noon's and overcast's suns were looked for (in workers)


def test_toggling_sun_shadows_changes_the_image_and_back(result):
    assert result["shadows_by_default"] is True
    assert result["lit_on"]["shadows"] and result["lit_on"]["sun"]
    assert result["changed"] > 0.005  # the building's shadow on the ground
    assert result["darker"] > 0.003  # ... is darker: the sun's share taken away there
    assert result["off_again"] < 1e-6  # off: exactly the unshadowed frame again
    assert not result["errors"], result["errors"]


def test_no_sun_no_shadows(result):
    assert result["sun_overcast"] is False
    assert result["overcast_refused"] and "no detected sun" in result["overcast_refused"]


def test_time_of_day_steps_convert_and_upload_nothing(result):
    assert result["tod_probe"] == "time of day"
    assert result["tod_lit"]["sun"] and result["tod_lit"]["shadows"]
    assert len(result["tod_lit"]["probes"]) == 2  # two neighbouring remainders cross-faded
    for job, running, _shown in result["tod_steps"]:
        assert not job and running == 0  # applied at once, no background job
    assert [s[2] for s in result["tod_steps"]] == [10.5, 12.0, 13.25, 15.75]
    assert result["tod_uploads"] == 0 and result["tod_conversions"] == 0
    assert result["tod_frames_differ"] > 1e-4  # and the light moves
    assert result["tod_step_ms"] < 50  # a uniform update (generous for a loaded CI box)
    assert not [n for n in result["probe_switch"] if n.startswith("time of day ")]  # the day's remainders


def test_gpu_blend_is_the_blend_of_the_frames_without_uploads(result):
    assert result["blend_probe"] == "blend"
    # noon's sun is split off whenever it is known (shadows only decide its visibility): the blend
    # cross-fades noon's sun-free remainder with overcast, and noon's sun is a light of its own
    assert result["blend_lit"]["probes"] == ["noon (sun split off)", "overcast"]
    assert result["blend_lit"]["weight"] == 0.5
    assert result["blend_linearity"] < 1e-5
    assert result["blend_uploads"] == 0 and result["blend_conversions"] == 0
    assert result["sun_blend"] is True  # noon's sun
    assert result["blend_shadow_lit"]["shadows"]
