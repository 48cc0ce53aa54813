"""Probe blends on the GPU, time-of-day lighting and the issue-9 renderer API for the GUI.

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


def _frame(renderer, settings=None):
    renderer.render(CAM, settings or RenderSettings(), 64, 48)
    return renderer.read_hdr().astype(np.float64)


def test_gpu_blend_is_the_blend_of_the_frames(renderer, smooth_fn):
    a, b = _sky(None, 1.0, smooth_fn), _sky(None, 0.3, smooth_fn)[:, ::-1].copy()
    renderer.set_scene(_scene())
    renderer.set_probe("a", a)
    fa = _frame(renderer)
    renderer.set_probe("b", b)
    fb = _frame(renderer)
    uploads = renderer.stats["probe_uploads"]
    for w in (0.0, 0.3, 1.0):
        renderer.set_blend("a", "b", w)
        got = _frame(renderer)
        np.testing.assert_allclose(got, (1 - w) * fa + w * fb, atol=2e-6 * fa.max())
    assert renderer.last_lighting["probes"] == ("b",)  # weight 1: b alone, no blend variant
    renderer.set_blend("a", "b", 0.3)
    _frame(renderer)
    assert renderer.last_lighting["probes"] == ("a", "b")
    assert renderer.stats["probe_uploads"] == uploads  # nothing converted or uploaded
    renderer.use_probe("a")                              # selecting a probe ends the blend
    np.testing.assert_array_equal(_frame(renderer), fa)
    with pytest.raises(InputError, match="no probe named 'nope'"):
        renderer.set_blend("a", "nope", 0.5)
    with pytest.raises(InputError):
        renderer.set_blend("a", "b", 1.5)


def test_time_of_day_state_lights_like_the_same_probe_uploaded(renderer, smooth_fn):
    skies = [_sky((1, 0.5, 0.3), 0.5, smooth_fn), _sky((-0.2, 1.0, 0.4), 0.8, smooth_fn),
             _sky((-1, 0.6, 0.2), 0.6, smooth_fn)]
    day = TimeOfDay(skies, [9.0, 12.0, 15.0])
    assert all(s is not None for s in day.suns)
    renderer.set_scene(_scene())
    names = renderer.set_time_of_day(day)
    assert names == ["time of day 0", "time of day 1", "time of day 2"]
    uploads = renderer.stats["probe_uploads"]
    for shadows in (True, False):
        settings = RenderSettings(sun_shadows=shadows)
        state = day.at(10.2)
        renderer.set_lighting(state)
        got = _frame(renderer, settings)
        assert renderer.last_lighting["sun"] and renderer.last_lighting["shadows"] == shadows
        assert renderer.last_lighting["probes"] == ("time of day 0", "time of day 1")
        assert renderer.stats["probe_uploads"] == uploads
        # the reference: the cross-faded remainder, its SH and the moved sun as one probe
        renderer.set_probe("ref", state.probe_latlong, irradiance_sh=state.irradiance_sh, sun=state.sun)
        ref = _frame(renderer, settings)
        uploads = renderer.stats["probe_uploads"]
        np.testing.assert_allclose(got, ref, atol=2e-3 * np.percentile(ref, 99))


def test_time_slider_sweep_uploads_nothing_and_moves_the_shadow(renderer, smooth_fn):
    skies = [_sky((1, 0.5, 0.3), 0.5, smooth_fn), _sky((-1, 0.6, 0.2), 0.6, smooth_fn)]
    day = TimeOfDay(skies, [9.0, 15.0])
    renderer.set_scene(_scene())
    renderer.set_time_of_day(day)
    uploads, passes = renderer.stats["probe_uploads"], renderer.stats["shadow_passes"]
    settings = RenderSettings(sun_shadows=True)
    frames = []
    for hour in (9.5, 11.0, 13.0, 14.5):
        renderer.set_lighting(day.at(hour))
        frames.append(_frame(renderer, settings))
        _frame(renderer, settings)  # the same state again: kept frame, no new shadow pass
    assert renderer.stats["probe_uploads"] == uploads
    assert renderer.stats["shadow_passes"] == passes + 4
    assert not np.allclose(frames[0], frames[-1])


def test_set_part_material_and_scene_probe_keeping(renderer, smooth_probe):
    scene = _scene()
    renderer.set_scene(scene)
    renderer.set_probe("smooth", smooth_probe)
    before = _frame(renderer)
    renderer.set_part_material("wall", Material("metal", "mirror", albedo=(0.9, 0.9, 0.9), f0=(0.9, 0.9, 0.9)))
    assert renderer.material_types_in_use() == {"diffuse", "glass", "mirror"}
    assert "mirror" in renderer.compiled_variants
    after = _frame(renderer)
    assert not np.array_equal(before, after)
    renderer.set_part_material(1, Material("w", "diffuse", albedo=(0.8, 0.5, 0.3)))
    np.testing.assert_array_equal(_frame(renderer), before)
    with pytest.raises(InputError, match="out of range"):
        renderer.set_part_material(7, Material("w", "diffuse"))
    with pytest.raises(InputError, match="no part named"):
        renderer.set_part_material("door", Material("w", "diffuse"))
    with pytest.raises(InputError, match="must be a relightviewer.scene.Material"):
        renderer.set_part_material(0, "mirror")
    # set_scene(keep_probes=True): the current probe stays current and uploaded
    assert renderer.is_uploaded("smooth")
    renderer.set_scene(_scene(), keep_probes=True)
    assert renderer.probe_name == "smooth" and renderer.is_uploaded("smooth")
    np.testing.assert_array_equal(_frame(renderer), before)


def test_shadow_settings_are_validated():
    s = RenderSettings(sun_shadows=True, shadow_map_size=1024, shadow_softness=0.0).validate()
    assert s.to_dict()["sun_shadows"] is True
    for bad in ({"shadow_map_size": 1000}, {"shadow_map_size": 128}, {"shadow_map_size": True},
                {"shadow_softness": -1.0}, {"shadow_softness": float("nan")}, {"sun_shadows": "yes"}):
        name = next(iter(bad))
        with pytest.raises(ValueError, match=name):
            RenderSettings().copy(**bad)


def test_mix_names_keep_the_mix_through_settings_probe(renderer, smooth_fn):
    a, b = _sky(None, 1.0, smooth_fn), _sky(None, 0.3, smooth_fn)
    renderer.set_scene(_scene())
    renderer.set_probe("a", a)
    renderer.set_probe("b", b)
    renderer.set_blend("a", "b", 0.5, name="hazy")
    assert renderer.mix_name == "hazy"
    _frame(renderer, RenderSettings(probe="hazy"))
    assert renderer.last_lighting["probes"] == ("a", "b")
    _frame(renderer, RenderSettings(probe="b"))         # another probe ends the mix
    assert renderer.last_lighting["probes"] == ("b",) and renderer.mix_name is None


def test_sun_checked(renderer, smooth_fn, smooth_probe):
    renderer.set_scene(_scene())
    renderer.set_probe("sunny", _sky((1, 0.5, 0.3), 0.5, smooth_fn))
    renderer.set_probe("smooth", smooth_probe)
    assert renderer.sun_checked("sunny") is None and renderer.sun_checked("smooth") is None
    _frame(renderer, RenderSettings(probe="sunny", sun_shadows=True))
    _frame(renderer, RenderSettings(probe="smooth", sun_shadows=True))
    assert renderer.sun_checked("sunny") is True and renderer.sun_checked("smooth") is False
    with pytest.raises(InputError, match="no uploaded probe"):
        renderer.sun_checked("nope")


def test_read_hdr_downsampled_is_the_block_mean(renderer, smooth_fn):
    renderer.set_scene(_scene())
    renderer.set_probe("a", _sky(None, 1.0, smooth_fn))
    renderer.render(CAM, RenderSettings(), 128, 64)
    full = renderer.read_hdr().astype(np.float64)
    small = renderer.read_hdr(max_size=16)
    assert small.shape == (8, 16, 3) and small.dtype == np.float32
    np.testing.assert_allclose(small, full.reshape(8, 8, 16, 8, 3).mean(axis=(1, 3)), rtol=1e-4, atol=1e-6)
    np.testing.assert_array_equal(renderer.read_hdr(max_size=128), renderer.read_hdr())
    np.testing.assert_array_equal(renderer.read_hdr(), full.astype(np.float32))  # the frame is intact
    with pytest.raises(ValueError):
        renderer.read_hdr(max_size=0)
