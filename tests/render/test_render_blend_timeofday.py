"""Probe blends on the GPU, time-of-day lighting and the issue-9 view API for the GUI.

A blend is linear in radiance, so the frame of ``(1 − w) A + w B`` (background, diffuse and
glass reflections) is ``(1 − w)`` frame(A) ``+ w`` frame(B); a time-of-day state lights like the
same remainder, SH and sun uploaded as one probe; neither converts or uploads a probe per step.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.lighting import TimeOfDay
from relightviewer.probe.layouts import latlong_directions
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl


def _scene() -> Scene:
    ground = quad("ground", (-3, 0, 3), (6, 0, 0), (0, 0, -6), Material("g", "diffuse", albedo=(0.6, 0.6, 0.6)))
    wall = quad("wall", (-1, 0, 0), (2, 0, 0), (0, 2, 0), Material("w", "diffuse", albedo=(0.8, 0.5, 0.3)))
    window = quad("window", (-0.5, 0.5, 0.01), (1, 0, 0), (0, 1, 0), Material("glass", "glass"))
    return Scene("yard", [ground, wall, window])


CAM = OrbitCamera(azimuth=20.0, elevation=25.0, distance=8.0, target=(0, 0.8, 0), fov_y=50.0)


def _sky(sun_dir, scale, smooth_fn, height=128):
    d = latlong_directions(height)
    sky = scale * smooth_fn(d)
    if sun_dir is not None:
        s = np.asarray(sun_dir, np.float64) / np.linalg.norm(sun_dir)
        sky[(d @ s) >= np.cos(np.radians(1.5))] += 3000.0
    return sky.astype(np.float32)


def _frame(view, settings=None):
    view.render(CAM, settings or RenderSettings(), 64, 48)
    return view.read_hdr().astype(np.float64)


def test_gpu_blend_is_the_blend_of_the_frames(view, smooth_fn):
    a, b = _sky(None, 1.0, smooth_fn), _sky(None, 0.3, smooth_fn)[:, ::-1].copy()
    view.set_scene(_scene())
    view.lighting.set_probe("a", a)
    fa = _frame(view)
    view.lighting.set_probe("b", b)
    fb = _frame(view)
    uploads = view.stats["probe_uploads"]
    for w in (0.0, 0.3, 1.0):
        view.lighting.set_blend("a", "b", w)
        got = _frame(view)
        np.testing.assert_allclose(got, (1 - w) * fa + w * fb, atol=2e-6 * fa.max())
    assert view.last_lighting["probes"] == ("b",)  # weight 1: b alone, no blend variant
    view.lighting.set_blend("a", "b", 0.3)
    _frame(view)
    assert view.last_lighting["probes"] == ("a", "b")
    assert view.stats["probe_uploads"] == uploads  # nothing converted or uploaded
    view.lighting.select("a")                              # selecting a probe ends the blend
    np.testing.assert_array_equal(_frame(view), fa)
    with pytest.raises(InputError, match="no probe named 'nope'"):
        view.lighting.set_blend("a", "nope", 0.5)
    with pytest.raises(InputError):
        view.lighting.set_blend("a", "b", 1.5)


def test_time_of_day_state_lights_like_the_same_probe_uploaded(view, smooth_fn):
    skies = [_sky((1, 0.5, 0.3), 0.5, smooth_fn), _sky((-0.2, 1.0, 0.4), 0.8, smooth_fn),
             _sky((-1, 0.6, 0.2), 0.6, smooth_fn)]
    day = TimeOfDay(skies, [9.0, 12.0, 15.0])
    assert all(s is not None for s in day.suns)
    view.set_scene(_scene())
    names = view.lighting.set_time_of_day(day)
    assert names == ["time of day 0", "time of day 1", "time of day 2"]
    view.lighting.set_state(day.at(10.2))
    _frame(view)  # the first frame uploads the two remainders it lights with, once
    uploads = view.stats["probe_uploads"]
    for shadows in (True, False):
        settings = RenderSettings(sun_shadows=shadows)
        state = day.at(10.2)
        view.lighting.set_state(state)
        got = _frame(view, settings)
        assert view.last_lighting["sun"] and view.last_lighting["shadows"] == shadows
        assert view.last_lighting["probes"] == ("time of day 0", "time of day 1")
        assert view.stats["probe_uploads"] == uploads
        # the reference: the cross-faded remainder, its SH and the moved sun as one probe
        view.lighting.set_probe("ref", state.probe_latlong, irradiance_sh=state.irradiance_sh, sun=state.sun)
        ref = _frame(view, settings)
        uploads = view.stats["probe_uploads"]
        np.testing.assert_allclose(got, ref, atol=2e-3 * np.percentile(ref, 99))


def test_time_slider_sweep_uploads_nothing_and_moves_the_shadow(view, smooth_fn):
    skies = [_sky((1, 0.5, 0.3), 0.5, smooth_fn), _sky((-1, 0.6, 0.2), 0.6, smooth_fn)]
    day = TimeOfDay(skies, [9.0, 15.0])
    view.set_scene(_scene())
    view.lighting.set_time_of_day(day)
    settings = RenderSettings(sun_shadows=True)
    view.lighting.set_state(day.at(12.0))
    _frame(view, settings)  # the first frame uploads the day's two remainders, once
    uploads, passes = view.stats["probe_uploads"], view.stats["shadow_passes"]
    frames = []
    for hour in (9.5, 11.0, 13.0, 14.5):
        view.lighting.set_state(day.at(hour))
        frames.append(_frame(view, settings))
        _frame(view, settings)  # the same state again: kept frame, no new shadow pass
    assert view.stats["probe_uploads"] == uploads
    assert view.stats["shadow_passes"] == passes + 4
    assert not np.allclose(frames[0], frames[-1])


def test_set_part_material_and_scene_probe_keeping(view, smooth_probe):
    scene = _scene()
    view.set_scene(scene)
    view.lighting.set_probe("smooth", smooth_probe)
    before = _frame(view)
    view.renderer.set_part_material("wall", Material("metal", "mirror", albedo=(0.9, 0.9, 0.9), f0=(0.9, 0.9, 0.9)))
    assert view.renderer.material_types_in_use() == {"diffuse", "glass", "mirror"}
    assert "mirror" in view.renderer.compiled_variants
    after = _frame(view)
    assert not np.array_equal(before, after)
    view.renderer.set_part_material(1, Material("w", "diffuse", albedo=(0.8, 0.5, 0.3)))
    np.testing.assert_array_equal(_frame(view), before)
    with pytest.raises(InputError, match="out of range"):
        view.renderer.set_part_material(7, Material("w", "diffuse"))
    with pytest.raises(InputError, match="no part named"):
        view.renderer.set_part_material("door", Material("w", "diffuse"))
    with pytest.raises(InputError, match="must be a relightviewer.scene.Material"):
        view.renderer.set_part_material(0, "mirror")
    # set_scene(keep_probes=True): the current probe stays current and uploaded
    assert view.lighting.is_ready("smooth")
    view.set_scene(_scene(), keep_probes=True)
    assert view.lighting.current_probe == "smooth" and view.lighting.is_ready("smooth")
    np.testing.assert_array_equal(_frame(view), before)


def test_shadow_settings_are_validated():
    s = RenderSettings(sun_shadows=True, shadow_map_size=1024, shadow_softness=0.0).validate()
    assert s.to_dict()["sun_shadows"] is True
    for bad in ({"shadow_map_size": 1000}, {"shadow_map_size": 128}, {"shadow_map_size": True},
                {"shadow_softness": -1.0}, {"shadow_softness": float("nan")}, {"sun_shadows": "yes"}):
        name = next(iter(bad))
        with pytest.raises(ValueError, match=name):
            RenderSettings().copy(**bad)


def test_mix_names_keep_the_mix_through_settings_probe(view, smooth_fn):
    a, b = _sky(None, 1.0, smooth_fn), _sky(None, 0.3, smooth_fn)
    view.set_scene(_scene())
    view.lighting.set_probe("a", a)
    view.lighting.set_probe("b", b)
    view.lighting.set_blend("a", "b", 0.5)
    assert view.lighting.current == "blend" and "blend" in view.lighting.probe_names()
    _frame(view, RenderSettings(probe="blend"))
    assert view.last_lighting["probes"] == ("a", "b")
    _frame(view, RenderSettings(probe="b"))         # another probe ends the mix
    assert view.last_lighting["probes"] == ("b",) and view.lighting.current == "b"
    _frame(view, RenderSettings(probe="blend"))     # and selecting the blend shows it again
    assert view.last_lighting["probes"] == ("a", "b")


def test_sun_checked(view, smooth_fn, smooth_probe):
    view.set_scene(_scene())
    view.lighting.set_probe("sunny", _sky((1, 0.5, 0.3), 0.5, smooth_fn))
    view.lighting.set_probe("smooth", smooth_probe)
    assert view.lighting.sun_status("sunny") is None and view.lighting.sun_status("smooth") is None
    _frame(view, RenderSettings(probe="sunny", sun_shadows=True))
    _frame(view, RenderSettings(probe="smooth", sun_shadows=True))
    assert view.lighting.sun_status("sunny") is True and view.lighting.sun_status("smooth") is False
    with pytest.raises(InputError, match="no probe named 'nope'"):
        view.lighting.sun_status("nope")


def test_read_hdr_downsampled_is_the_block_mean(view, smooth_fn):
    view.set_scene(_scene())
    view.lighting.set_probe("a", _sky(None, 1.0, smooth_fn))
    view.render(CAM, RenderSettings(), 128, 64)
    full = view.read_hdr().astype(np.float64)
    small = view.read_hdr(max_size=16)
    assert small.shape == (8, 16, 3) and small.dtype == np.float32
    np.testing.assert_allclose(small, full.reshape(8, 8, 16, 8, 3).mean(axis=(1, 3)), rtol=1e-4, atol=1e-6)
    np.testing.assert_array_equal(view.read_hdr(max_size=128), view.read_hdr())
    np.testing.assert_array_equal(view.read_hdr(), full.astype(np.float32))  # the frame is intact
    with pytest.raises(ValueError):
        view.read_hdr(max_size=0)
