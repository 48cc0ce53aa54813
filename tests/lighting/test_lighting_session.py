"""The lighting session (GL-free): probe set, modes, sun splits and versions, resolved into one
immutable FrameLighting per frame."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.lighting import TimeOfDay
from relightviewer.lighting.session import BLEND, NEUTRAL, TIME_OF_DAY, FrameLighting, LightingSession
from relightviewer.probe.layouts import latlong_directions
from relightviewer.scene import ProbeSource, Scene


def sky(sun_dir=None, level=1.0, h=128):
    """A smooth sky (brighter up), with a sun disc of 1.5° radius towards ``sun_dir`` when given."""
    d = latlong_directions(h)
    img = (level * (0.5 + 0.4 * d[..., 1:2]) * np.array([1.0, 0.9, 0.8])).astype(np.float32)
    if sun_dir is not None:
        s = np.asarray(sun_dir, np.float64) / np.linalg.norm(sun_dir)
        img[(d @ s) >= np.cos(np.radians(1.5))] += 3000.0
    return img


def test_starts_neutral_and_lists_nothing():
    s = LightingSession()
    light = s.resolve()
    assert light.name == NEUTRAL and s.probe_names() == []
    assert light.environment.cube.shape == (6, 4, 4, 3) and not light.shadows


def test_frame_lighting_is_immutable_and_keyed_by_content():
    s = LightingSession()
    s.set_probe("a", sky())
    light = s.resolve()
    with pytest.raises(dataclasses.FrozenInstanceError):
        light.weight = 0.5
    with pytest.raises(ValueError):
        light.environment.cube[0, 0, 0, 0] = 1.0  # read-only arrays
    assert s.resolve().key == light.key  # nothing changed: the renderer keeps its frame
    s.set_probe("a", sky(level=2.0))  # replaced under its name: a new version, a new key
    assert s.resolve().key != light.key and s.resolve().environment.key == ("a", 2, "whole")


def test_scene_probes_load_on_first_use_and_keep_order():
    scene = Scene("s", [], probes=[ProbeSource("dawn", image=sky(level=0.3)), ProbeSource("noon", image=sky())],
                  default_probe="noon")
    s = LightingSession()
    s.set_scene(scene)
    assert s.probe_names() == ["dawn", "noon"] and s.current == "noon"
    assert s.is_ready("noon") and not s.is_ready("dawn")
    s.add_probe(s.prepare_source("dawn"), select=False)
    assert s.is_ready("dawn") and s.current == "noon"
    s.select("dawn")
    assert s.resolve().probes == ("dawn",)
    with pytest.raises(InputError, match="no probe named 'dusk'"):
        s.select("dusk")


def test_blend_mixes_sh_by_linearity_and_ends_on_select():
    s = LightingSession()
    s.set_probe("a", sky(level=1.0))
    s.set_probe("b", sky(level=0.2)[:, ::-1].copy())
    a, b = s.cpu_probe("a").irradiance_sh, s.cpu_probe("b").irradiance_sh
    s.set_blend("a", "b", 0.25)
    light = s.resolve()
    assert light.name == BLEND and light.probes == ("a", "b") and light.weight == 0.25
    np.testing.assert_allclose(light.irradiance_sh, 0.75 * a + 0.25 * b, rtol=1e-6)
    s.set_blend("a", "b", 1.0)
    assert s.resolve().probes == ("b",) and s.resolve().environment_b is None  # b alone
    s.select("a")
    assert s.resolve().name == "a" and BLEND in s.probe_names()  # the blend stays selectable
    s.select(BLEND)
    assert s.resolve().name == BLEND
    with pytest.raises(InputError, match="weight"):
        s.set_blend("a", "b", 2.0)
    with pytest.raises(InputError, match="cannot blend"):
        s.set_blend("a", BLEND, 0.5)


def test_sun_split_waits_or_runs_and_stale_splits_are_dropped():
    s = LightingSession()
    s.set_probe("sunny", sky((0.3, 0.6, -0.7)))
    s.set_probe("flat", sky())
    s.select("sunny")
    assert s.sun_status() is None and s.sun_pending() == ["sunny"]
    light = s.resolve(sun_shadows=True, wait_for_sun=False)  # the GUI: lit whole, split pending
    assert light.pending_sun == ("sunny",) and light.sun is None and not light.shadows
    prepared = s.prepare_sun_split("sunny")  # a worker's job
    s.set_probe("sunny", sky((0.3, 0.6, -0.7), level=1.5))  # replaced meanwhile
    assert s.set_sun_split(prepared) is False and s.sun_status("sunny") is None  # stale: dropped
    light = s.resolve(sun_shadows=True)  # the command line: split now
    assert light.shadows and light.sun is not None and light.environment.key[2] == "sun-free"
    assert s.sun_status("sunny") is True and s.stats["sun_splits"] == 2
    unshadowed = s.resolve(sun_shadows=False)  # the sun stays a directional light; shadows are visibility only
    assert unshadowed.sun is light.sun and not unshadowed.shadows and unshadowed.environment is light.environment
    s.select("flat")
    assert s.resolve(sun_shadows=True).sun is None and s.sun_status("flat") is False


def test_time_of_day_steps_are_uniform_updates():
    day = TimeOfDay([sky((1, 0.5, 0.3)), sky((-0.2, 1.0, 0.4))], [9.0, 15.0])
    s = LightingSession()
    names = s.set_time_of_day(day)
    assert names == ["time of day 0", "time of day 1"] and TIME_OF_DAY in s.probe_names()
    assert not [n for n in s.probe_names() if n.startswith("time of day ")]  # remainders are not listed
    prepared = s.stats["probes_prepared"]
    state = s.set_hour(12.0)
    light = s.resolve()
    assert light.name == TIME_OF_DAY and light.probes == tuple(names) and light.weight == pytest.approx(0.5)
    assert light.sun is state.sun and light.sun is not None  # one moved sun, lit directionally
    s.set_hour(99.0)  # clamped to the day
    assert s.resolve().probes == ("time of day 1",)
    assert s.stats["probes_prepared"] == prepared  # nothing converted per step
    assert len(s.environments()) == 6  # neutral + the two remainders, each with its irradiance cube, held once


def test_non_finite_probe_is_refused_with_one_scan(monkeypatch):
    import relightviewer.validate as V

    bad = sky()
    bad[3, 4, 1] = np.nan
    s = LightingSession()
    with pytest.raises(InputError, match="probe 'bad': 1 non-finite value"):
        s.set_probe("bad", bad)
    assert s.resolve().name == NEUTRAL  # nothing changed
    scans = []
    real = V._count_nonfinite
    monkeypatch.setattr(V, "_count_nonfinite", lambda a: scans.append(a.shape) or real(a))
    s.prepare_probe("good", sky())  # cube conversion and SH projection trust the one check
    assert [shape for shape in scans if len(shape) >= 3] == [(128, 256, 3)]


def test_frame_lighting_type():
    s = LightingSession()
    assert isinstance(s.resolve(), FrameLighting)


def test_diffuse_model_is_sh_only_within_tolerance_of_exact():
    from relightviewer.diffuse.exact import exact_irradiance_map
    from relightviewer.lighting.session import SH_TOLERANCE

    s = LightingSession()
    s.set_probe("smooth", sky())
    smooth = s.resolve()
    assert smooth.diffuse_model == "sh9" and smooth.sh_error <= SH_TOLERANCE and smooth.irradiance is None
    hard = sky()
    hard[: hard.shape[0] // 2, : hard.shape[1] // 8] = 60.0  # a large bright window: no sun, not smooth
    s.set_probe("window", hard)
    light = s.resolve()
    assert light.pending_sun == () and light.sun is None  # nothing compact to split off
    assert light.diffuse_model == "cube" and light.sh_error > SH_TOLERANCE
    exact = exact_irradiance_map(hard, "cube", light.irradiance.size)  # full-resolution reference
    np.testing.assert_allclose(light.irradiance.cube, exact, rtol=5e-3)
    s.set_blend("smooth", "window", 0.5)  # one model for both probes of a blend
    blend = s.resolve()
    assert blend.diffuse_model == "cube" and blend.irradiance is not None and blend.irradiance_b is not None


def test_a_given_diffuse_probe_lights_as_it_is():
    s = LightingSession()
    given = np.full((6, 8, 8, 3), 2.0, np.float32)
    given[2] = 5.0  # +Y brighter: not what the probe itself would give
    s.set_probe("p", sky((0.3, 0.6, -0.7)), diffuse=given)
    light = s.resolve(sun_shadows=True)
    assert light.diffuse_model == "given" and light.sun is None and light.pending_sun == ()
    np.testing.assert_array_equal(light.irradiance.cube, given)
