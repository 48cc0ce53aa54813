"""The shared real probes: SH against exact, the rooitou_park sun, sun detection and splitting."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse import (
    compute_irradiance,
    detect_sun,
    irradiance_map,
    split_sun,
    sun_irradiance,
)
from relightviewer.diffuse.exact import box_downsample_latlong, exact_irradiance_map
from relightviewer.errors import InputError
from relightviewer.imageio import read_image
from relightviewer.probe.layouts import direction_to_latlong, latlong_directions, latlong_solid_angles

_CACHE: dict = {}


def _probe(path, factor=4):
    key = (str(path), factor)
    if key not in _CACHE:
        full = read_image(path)
        _CACHE[key] = full if factor == 1 else box_downsample_latlong(full, factor)
    return _CACHE[key]


def _rel(e, ref):
    r = np.abs(e.astype(np.float64) - ref) / ref.reshape(-1, 3).mean(axis=0)
    return float(r.mean()), float(r.max())


def test_sh_order2_against_exact_on_the_shared_probes(probe_files, capsys):
    """Report mean and max error of SH order 2 (no window) against the exact sum, 256x128 probes."""
    rows = []
    for path in probe_files:
        probe = _probe(path)
        ref = exact_irradiance_map(probe, "latlong", 32).astype(np.float64)
        sh = irradiance_map(probe, "sh", size=32, order=2)
        mean, worst = _rel(sh, ref)
        rows.append((path.stem, mean, worst, float(probe.max())))
    with capsys.disabled():
        print("\nSH order 2 vs exact (256x128 source, 64x32 map):  probe  mean %  max %  peak radiance")
        for name, mean, worst, peak in rows:
            print(f"  {name:28s} {100 * mean:6.2f} {100 * worst:6.2f} {peak:10.1f}")
    by_name = {r[0]: r for r in rows}
    for name, mean, worst, _ in rows:
        assert 0 < mean < worst < 0.5 and mean < 0.12, name
    if "forest_slope_1k" in by_name:  # overcast: SH order 2 is good to a few percent
        assert by_name["forest_slope_1k"][2] < 0.05
    if "rooitou_park_1k" in by_name:  # the sun: SH fails by tens of percent
        assert by_name["rooitou_park_1k"][2] > 0.2


def test_rooitou_park_irradiance_is_finite_and_non_negative(shared_data):
    probe = _probe(shared_data / "probes" / "rooitou_park_1k.hdr", 1)
    assert probe.max() > 65504  # the sun is past the float16 limit
    for method, options in (("sh", {}), ("sh", {"window": "dering"}), ("sh", {"order": 4, "window": "hann"}),
                            ("exact", {"source_height": 64}), ("auto", {})):
        for layout in ("latlong", "cube"):
            e = irradiance_map(probe, method, layout=layout, size=16, **options)
            assert e.dtype == np.float32
            assert np.all(np.isfinite(e)) and e.min() >= 0, (method, options, layout)


def test_radiance_scale_survives_float32_end_to_end(shared_data):
    # E is linear in L: scaled by 1e5 the sun's irradiance goes far past 65504 and must stay exact.
    probe = _probe(shared_data / "probes" / "rooitou_park_1k.hdr")
    e1 = irradiance_map(probe, "exact", size=8, source_height=32)
    e2 = irradiance_map(probe * np.float32(1e5), "exact", size=8, source_height=32)
    assert e2.max() > 1e5 * 65504 / 1e5 and np.all(np.isfinite(e2))
    np.testing.assert_allclose(e2, 1e5 * e1, rtol=1e-5)


def test_auto_on_the_shared_probes_is_within_tolerance(probe_files):
    for path in probe_files:
        probe = _probe(path)
        ref = exact_irradiance_map(probe, "latlong", 32).astype(np.float64)
        res = compute_irradiance(probe, "auto", size=32)
        mean, worst = _rel(res.map, ref)
        assert worst < 0.02 and mean < 2e-3, (path.stem, res.describe(), mean, worst)


@pytest.mark.parametrize(
    "name,has_sun",
    [("rooitou_park_1k", True), ("immenstadter_horn_1k", True), ("venice_sunset_1k", True),
     ("forest_slope_1k", False), ("kiara_1_dawn_1k", False), ("studio_small_03_1k", False),
     ("empty_warehouse_01_1k", False)],
)
def test_detect_sun_on_the_shared_probes(shared_data, name, has_sun):
    path = shared_data / "probes" / f"{name}.hdr"
    if not path.exists():
        pytest.skip(f"{path} missing")
    probe = _probe(path, 1)
    sun = detect_sun(probe)
    assert (sun is not None) == has_sun
    if sun is None:
        return
    # direction: at the brightest pixel, within the region's size
    y = probe @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    py, px = np.unravel_index(np.argmax(y), y.shape)
    x, yy = direction_to_latlong(sun.direction, *y.shape)
    assert abs(float(yy) - (py + 0.5)) < 3 and abs(float(x) - (px + 0.5)) < 3
    assert sun.solid_angle < 5e-3 and np.degrees(sun.angular_radius) < 2.5
    # a sunset sun may have no blue above the sky behind it (venice: 0), but it has luminance
    assert np.all(sun.irradiance >= 0) and sun.irradiance @ [0.2126, 0.7152, 0.0722] > 0
    assert 0 < sun.power_fraction < 1
    np.testing.assert_allclose(sun.radiance * sun.solid_angle, sun.irradiance)


def test_split_sun_conserves_power_and_irradiance(shared_data):
    probe = _probe(shared_data / "probes" / "rooitou_park_1k.hdr", 1)
    rest, sun = split_sun(probe)
    assert sun is not None and rest.dtype == np.float32
    assert rest.max() < 0.05 * probe.max()  # the sun is gone (its glare, ~1 % of the peak, stays)
    py, px = np.unravel_index(np.argmax(probe.sum(axis=-1)), probe.shape[:2])
    np.testing.assert_allclose(rest[py, px], sun.fill, rtol=1e-6)
    sa = latlong_solid_angles(*probe.shape[:2])[..., None]
    np.testing.assert_allclose((rest * sa).sum(axis=(0, 1)) + sun.irradiance, (probe * sa).sum(axis=(0, 1)),
                               rtol=1e-5)
    # irradiance: rest (exact) + sun as a directional light = the whole probe, to within the sun's size
    size = 16
    whole = exact_irradiance_map(probe, "latlong", size, 128).astype(np.float64)
    parts = exact_irradiance_map(rest, "latlong", size, 128) + sun_irradiance(sun, latlong_directions(size))
    assert np.abs(parts - whole).max() < 5e-3 * whole.mean()
    # SH of the sunless rest is much better: the sun was what made SH fail
    ref_rest = exact_irradiance_map(rest, "latlong", size, 128).astype(np.float64)
    err_rest = _rel(irradiance_map(rest, "sh", size=size), ref_rest)[1]
    err_whole = _rel(irradiance_map(probe, "sh", size=size), whole)[1]
    assert err_rest < 0.5 * err_whole


def test_split_sun_without_a_sun_returns_the_probe():
    probe = np.full((16, 32, 3), 0.5, np.float32)
    rest, sun = split_sun(probe)
    assert sun is None and np.array_equal(rest, probe) and rest is not probe
    assert detect_sun(np.zeros((4, 8, 3), np.float32)) is None


def test_synthetic_sun_is_found_with_exact_power():
    h = 128
    probe = np.full((h, 2 * h, 3), 0.3, np.float32)
    probe[40:42, 77:79] = np.array([2e5, 1.8e5, 1.5e5], np.float32)  # 4 pixels
    sun = detect_sun(probe)
    sa = latlong_solid_angles(h)
    expected = ((np.array([2e5, 1.8e5, 1.5e5]) - 0.3)[None, :] * sa[40:42, 77:79].reshape(-1, 1)).sum(axis=0)
    np.testing.assert_allclose(sun.irradiance, expected, rtol=1e-9)
    assert sun.pixels == 4
    np.testing.assert_allclose(sun.fill, 0.3, rtol=1e-6)
    t, p = np.pi * 41 / h, 2 * np.pi * (78 / (2 * h) - 0.5)  # the corner shared by the 4 pixels
    centre = np.array([np.sin(t) * np.sin(p), np.cos(t), -np.sin(t) * np.cos(p)])
    assert np.degrees(np.arccos(np.clip(sun.direction @ centre, -1, 1))) < 0.3
    # across the ±180° seam: the region wraps
    wrapped = np.full((h, 2 * h, 3), 0.3, np.float32)
    wrapped[60, [0, 2 * h - 1]] = 3e5
    sun = detect_sun(wrapped)
    assert sun is not None and sun.pixels == 2
    np.testing.assert_allclose(sun.direction, [0, np.cos(np.pi * 60.5 / h), np.sin(np.pi * 60.5 / h)], atol=1e-3)


def test_cube_and_latlong_files_of_one_scene_give_one_irradiance(shared_data):
    # OpenEXR's Kerner environment as a cube strip and as a lat-long: read through probe.io and
    # convert_probe, both must light alike (pins orientation through the whole chain).
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import read_probe

    folder = shared_data / "cubemaps"
    cube, layout = read_probe(folder / "KernerEnvCube.exr")
    ll, ll_layout = read_probe(folder / "KernerEnvLatLong.exr")
    assert ll_layout == "latlong"
    from_cube = convert_probe(cube, layout, "latlong", size=128)
    e_cube = irradiance_map(from_cube, "exact", size=16, source_height=64)
    e_ll = irradiance_map(ll, "exact", size=16, source_height=64)
    assert np.abs(e_cube - e_ll).max() < 0.03 * e_ll.mean()


def test_sun_detection_checks_the_probe_by_the_array_policy():
    sky = np.ones((16, 32, 3), np.float32)
    sky[5, 9] = 5e4
    sky[0, 0, 0] = np.nan
    with pytest.raises(InputError, match=r"probe: 1 non-finite value \(NaN or inf\)"):
        split_sun(sky)
    with pytest.raises(InputError, match="probe: 1 non-finite value"):
        detect_sun(sky)
    sky[0, 0, 0] = 1.0
    out, info = split_sun(sky.astype(np.float64))  # float64 kept for the sums, float32 out
    assert out.dtype == np.float32 and info is not None and out.max() < 10
