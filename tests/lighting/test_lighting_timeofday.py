"""Time of day: one sun moved along its path, remainders cross-faded, cheap queries, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.diffuse.exact import LUMINANCE
from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_project
from relightviewer.diffuse.sun import SunInfo, detect_sun, split_sun
from relightviewer.errors import FormatError, InputError, ShapeMismatchError
from relightviewer.imageio import write_image
from relightviewer.lighting import TimeOfDay, blend_probes, fit_solar_path, read_times_file, slerp
from relightviewer.probe.layouts import direction_to_latlong, latlong_directions, latlong_solid_angles
from relightviewer.scene import ProbeSource, default_scene_path
from relightviewer.synth.sky import solar_direction


def angle_deg(a, b) -> float:
    a = np.asarray(a, np.float64) / np.linalg.norm(a)
    b = np.asarray(b, np.float64) / np.linalg.norm(b)
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b)))


def sky_with_sun(height: int, direction=None, value: float = 2e5, level: float = 1.0) -> np.ndarray:
    d = latlong_directions(height)
    out = (level * np.where(d[..., 1:2] > 0, 0.6 + 0.4 * d[..., 1:2], 0.2) * np.array([0.5, 0.7, 1.0]))
    out = out.astype(np.float32)
    if direction is not None:
        x, y = direction_to_latlong(np.asarray(direction, np.float64)[None], height)
        out[int(np.ravel(y)[0]), int(np.ravel(x)[0]) % (2 * height)] = value
    return out


def power(latlong) -> float:
    return float(((latlong.astype(np.float64) @ LUMINANCE) * latlong_solid_angles(latlong.shape[0])).sum())


def make_sun(direction, irradiance) -> SunInfo:
    e = np.asarray(irradiance, np.float64)
    omega = 6.8e-5
    return SunInfo(direction=np.asarray(direction, np.float64), solid_angle=omega, radiance=e / omega, irradiance=e,
                   angular_radius=math.acos(1 - omega / (2 * math.pi)), peak=float(e @ LUMINANCE) / omega, pixels=1,
                   fill=np.zeros(3), power_fraction=0.5)


@pytest.fixture(scope="module")
def two_suns():
    da = solar_direction(9.0)
    db = solar_direction(11.0)
    a, b = sky_with_sun(32, da), sky_with_sun(32, db, value=3e5, level=1.3)
    return a, b, TimeOfDay([a, b], [9.0, 11.0], names=["nine", "eleven"])


def test_one_sun_of_the_interpolated_power_at_the_interpolated_direction(two_suns):
    a, b, day = two_suns
    sa, sb = day.suns
    assert sa is not None and sb is not None and day.path is None  # two suns: great circle
    for w in (0.25, 0.5, 0.9):
        state = day.at(9.0 + 2.0 * w)
        assert state.lower == 0 and state.upper == 1 and state.weight == pytest.approx(w)
        sun = state.sun
        np.testing.assert_allclose(sun.irradiance, (1 - w) * sa.irradiance + w * sb.irradiance, rtol=1e-12)
        np.testing.assert_allclose(sun.direction, slerp(sa.direction, sb.direction, w), atol=1e-12)
        np.testing.assert_allclose(sun.radiance * sun.solid_angle, sun.irradiance, rtol=1e-12)
        assert angle_deg(sun.direction, sa.direction) == pytest.approx(w * angle_deg(sa.direction, sb.direction),
                                                                       rel=1e-9)
        # the remainder carries no sun at all; putting the one sun back gives exactly one
        assert detect_sun(state.probe_latlong) is None
        rest, found = split_sun(state.probe_with_sun())
        assert found is not None and found.pixels == 1
        np.testing.assert_allclose(found.irradiance, sun.irradiance, rtol=2e-3)
        assert detect_sun(rest) is None
        # total power is the cross-fade's: only the sun's position differs
        total = power(state.probe_latlong) + float(sun.irradiance @ LUMINANCE)
        assert total == pytest.approx((1 - w) * power(a) + w * power(b), rel=1e-5)
        assert sun.power_fraction == pytest.approx(float(sun.irradiance @ LUMINANCE) / total, rel=1e-5)


def test_a_plain_cross_fade_would_show_two_half_bright_suns(two_suns):
    a, b, day = two_suns
    naive = blend_probes(a, b, 0.5)
    rest, first = split_sun(naive)
    second = detect_sun(rest)
    assert first is not None and second is not None  # the failure the sun mover avoids
    state_sun = day.at(10.0).sun
    assert float(first.irradiance @ LUMINANCE) < 0.7 * float(state_sun.irradiance @ LUMINANCE)


def test_capture_times_give_the_probes_themselves(two_suns):
    a, b, day = two_suns
    for i, hour in enumerate(day.times):
        state = day.at(hour)
        assert state.lower == state.upper == i and state.weight == 0.0
        assert state.sun is day.suns[i]
        assert np.array_equal(state.probe_latlong, day.remainders[i])
    rest_a, sun_a = split_sun(a)
    assert np.array_equal(day.remainders[0], rest_a)
    np.testing.assert_array_equal(day.suns[0].irradiance, sun_a.irradiance)


def test_state_sh_is_the_sh_of_the_state_probe(two_suns):
    _, _, day = two_suns
    state = day.at(10.3)
    want = sh_irradiance_coeffs(sh_project(state.probe_latlong))
    assert state.irradiance_sh.dtype == np.float32 and state.irradiance_sh.shape == (9, 3)
    np.testing.assert_allclose(state.irradiance_sh, want, rtol=0, atol=1e-5 * np.abs(want).max())
    np.testing.assert_allclose(state.radiance_sh, sh_project(state.probe_latlong), rtol=0,
                               atol=1e-6 * np.abs(want).max())


def test_hours_outside_the_range_are_refused_or_clamped(two_suns):
    _, _, day = two_suns
    with pytest.raises(InputError, match=r"outside the captured range 9-11 h.*clamp=True"):
        day.at(8.5)
    with pytest.raises(InputError, match="outside"):
        day.at(11.01)
    with pytest.raises(InputError, match="finite"):
        day.at(float("nan"))
    with pytest.raises(InputError, match="number"):
        day.at("noon")
    early = day.at(5.0, clamp=True)
    assert early.hour == 9.0 and early.sun is day.suns[0]
    assert day.at(23.0, clamp=True).sun is day.suns[1]
    assert (day.start, day.end, len(day)) == (9.0, 11.0, 2)


def test_the_sun_follows_the_solar_path_not_the_great_circle():
    """Away from the equinox the sun's daily path is a small circle: the fit follows it."""
    hours = [8.0, 10.0, 12.0, 14.0, 16.0]
    day_of_year = 172  # June solstice
    suns = [make_sun(solar_direction(h, day_of_year), [5.0, 4.5, 4.0]) for h in hours]
    rest = [np.full((8, 16, 3), 0.5, np.float32) for _ in hours]
    day = TimeOfDay(rest, hours, suns)
    assert day.path is not None
    assert abs(day.path.rate_deg_per_hour) == pytest.approx(15.0, abs=1e-6)
    assert day.path.residual_deg < 1e-6
    for h in (9.0, 11.0, 12.7, 15.5):
        got = day.at(h).sun.direction
        assert angle_deg(got, solar_direction(h, day_of_year)) < 1e-5
    i = 1
    great_circle = slerp(suns[i].direction, suns[i + 1].direction, 0.5)
    assert angle_deg(great_circle, solar_direction(11.0, day_of_year)) > 0.1  # what the path fit avoids


def test_a_lone_sun_fades_and_moves_along_the_fitted_path():
    hours = [8.0, 10.0, 12.0, 14.0]
    suns = [make_sun(solar_direction(h), [3.0, 3.0, 3.0]) for h in hours[:3]] + [None]
    rest = [np.full((8, 16, 3), 0.5, np.float32) for _ in hours]
    day = TimeOfDay(rest, hours, suns)
    assert day.path is not None
    state = day.at(13.0)
    np.testing.assert_allclose(state.sun.irradiance, 0.5 * suns[2].irradiance, rtol=1e-12)
    assert angle_deg(state.sun.direction, solar_direction(13.0)) < 1e-5
    assert day.at(14.0).sun is None
    # a lone sun at the upper neighbour is moved back along the path
    late = TimeOfDay(rest, hours, [None] + [make_sun(solar_direction(h), [3.0, 3.0, 3.0]) for h in hours[1:]])
    early = late.at(9.0).sun
    np.testing.assert_allclose(early.irradiance, [1.5, 1.5, 1.5], rtol=1e-12)
    assert angle_deg(early.direction, solar_direction(9.0)) < 1e-5
    # without a path (two probes), the lone sun fades in place
    two = TimeOfDay(rest[2:], hours[2:], suns[2:])
    faded = two.at(12.5).sun
    np.testing.assert_allclose(faded.irradiance, 0.75 * suns[2].irradiance, rtol=1e-12)
    np.testing.assert_allclose(faded.direction, suns[2].direction, atol=1e-12)


def test_path_fit_refuses_what_is_no_path():
    t = np.array([8.0, 10.0, 12.0])
    same = np.tile(solar_direction(10.0), (3, 1))
    assert fit_solar_path(same, t) is None
    back_and_forth = np.array([solar_direction(8.0), solar_direction(12.0), solar_direction(10.0)])
    assert fit_solar_path(back_and_forth, t) is None
    assert fit_solar_path(np.array([solar_direction(8.0), solar_direction(10.0)]), t[:2]) is None
    good = np.array([solar_direction(h) for h in t])
    assert fit_solar_path(good, t) is not None
    assert fit_solar_path(good, t / 2.0) is None  # 30 °/h: not a sun (wrong times, or not one day)


def test_split_off_plain_fade_sizes_and_windows():
    a = sky_with_sun(16, solar_direction(9.0))
    b = sky_with_sun(32, solar_direction(11.0))
    plain = TimeOfDay([a, b], [9, 11], split=False)
    assert plain.suns == (None, None) and plain.at(10).sun is None
    assert plain.remainders.shape == (2, 32, 64, 3)  # resampled to the larger
    dering = TimeOfDay([a, b], [9, 11], window="dering")
    s = dering.at(10.0)
    np.testing.assert_allclose(s.irradiance_sh, sh_irradiance_coeffs(s.radiance_sh, "dering"), rtol=1e-6)


def test_input_errors():
    a = sky_with_sun(8)
    with pytest.raises(InputError, match="same capture time"):
        TimeOfDay([a, a], [10, 10.0])
    with pytest.raises(ShapeMismatchError, match="2 probes but 1"):
        TimeOfDay([a, a], [10])
    with pytest.raises(ShapeMismatchError, match="lat-long"):
        TimeOfDay([np.ones((6, 4, 4, 3), np.float32)], [10])
    with pytest.raises(InputError, match="between 0 and 24"):
        TimeOfDay([a], [25])
    with pytest.raises(InputError, match="at least one"):
        TimeOfDay([], [])
    day = TimeOfDay([a, a * 2, a * 3], [14, 10, 12], names=["c", "a", "b"])
    assert day.times == (10.0, 12.0, 14.0) and day.names == ("a", "b", "c")
    np.testing.assert_allclose(day.at(11).probe_latlong, 2.5 * a, rtol=1e-6)


def test_folder_and_times_file(tmp_path):
    for name, level in (("dawn.exr", 1.0), ("noon.exr", 2.0), ("dusk.exr", 1.5)):
        write_image(tmp_path / name, sky_with_sun(16, level=level))
    (tmp_path / "times.txt").write_text("# a day\n\ndawn.exr 7:30\nnoon.exr   12  # solar noon\ndusk.exr 16.5\n")
    assert read_times_file(tmp_path / "times.txt") == [("dawn.exr", 7.5), ("noon.exr", 12.0), ("dusk.exr", 16.5)]
    day = TimeOfDay.from_folder(tmp_path)
    assert day.times == (7.5, 12.0, 16.5) and day.names == ("dawn.exr", "noon.exr", "dusk.exr")
    np.testing.assert_allclose(day.at(14.25).probe_latlong, 1.75 * sky_with_sun(16), rtol=1e-5)

    bad = tmp_path / "bad.txt"
    bad.write_text("dawn.exr 7\nnoon.exr midday\n")
    with pytest.raises(FormatError, match=r"bad.txt, line 2.*midday"):
        TimeOfDay.from_folder(tmp_path, bad)
    bad.write_text("dawn.exr 25\n")
    with pytest.raises(FormatError, match="line 1.*between 0 and 24"):
        read_times_file(bad)
    bad.write_text("missing.exr 9\n")
    with pytest.raises(InputError, match="missing.exr"):
        TimeOfDay.from_folder(tmp_path, bad)
    bad.write_text("# nothing\n")
    with pytest.raises(InputError, match="lists no probes"):
        read_times_file(bad)
    (tmp_path / "times.txt").unlink()
    with pytest.raises(InputError, match="times.txt"):
        TimeOfDay.from_folder(tmp_path)


def test_scene_object_with_in_memory_probes():
    class FakeScene:
        name = "fake"
        probes = [ProbeSource("overcast", image=sky_with_sun(8)),
                  ProbeSource("late", image=sky_with_sun(8, level=3.0), time=15.0),
                  ProbeSource("early", image=sky_with_sun(8), time=9.0)]

    day = TimeOfDay.from_scene(FakeScene())
    assert day.names == ("early", "late") and day.times == (9.0, 15.0)
    FakeScene.probes = FakeScene.probes[:1]
    with pytest.raises(InputError, match="no probe has a"):
        TimeOfDay.from_scene(FakeScene())


def test_default_scene_day():
    path = default_scene_path()
    if path is None:
        pytest.skip("assets/default_scene is not built")
    calls = []
    day = TimeOfDay.from_scene(path.parent, progress=lambda f, m: calls.append(f))
    assert calls and calls[-1] == 1.0 and all(0 <= f <= 1 for f in calls)
    assert day.times == (8.0, 10.0, 12.0, 14.0, 16.0)  # the overcast sky has no time
    assert all(s is not None for s in day.suns)
    assert day.path is not None and abs(day.path.rate_deg_per_hour) == pytest.approx(15.0, abs=0.3)
    for h in (9.0, 11.0, 13.5, 15.0):
        sun = day.at(h).sun
        # the build centres each sun on a 512x256 pixel (<= 0.35 deg off): the path inherits that
        assert angle_deg(sun.direction, solar_direction(h)) < 0.6
    s10, s11, s12 = day.at(10.0).sun, day.at(11.0).sun, day.at(12.0).sun
    assert angle_deg(s10.direction, s11.direction) == pytest.approx(15.0, abs=0.6)
    np.testing.assert_allclose(s11.irradiance, 0.5 * (s10.irradiance + s12.irradiance), rtol=1e-12)
