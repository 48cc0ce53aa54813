"""Brute-force irradiance: furnace, closed forms, downsampled sources, FFT path, extremes, auto."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse import compute_irradiance, irradiance_map
from relightviewer.diffuse.auto import choose_method
from relightviewer.diffuse.exact import (
    box_downsample_latlong,
    coarsen_patches,
    exact_irradiance,
    exact_irradiance_latlong,
    exact_irradiance_map,
    latlong_patches,
    latlong_pixel_moments,
    output_directions,
)
from relightviewer.errors import InputError
from relightviewer.probe.layouts import cube_directions, latlong_directions, latlong_solid_angles


def _random_dirs(n, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _sky(h=64, seed=0):
    """A smooth, positive synthetic sky (gradient + a soft lobe)."""
    d = latlong_directions(h)
    lobe = np.exp(8.0 * (d @ np.array([0.6, 0.5, -0.62]) - 1.0))
    base = 0.4 + 0.6 * np.clip(d[..., 1], 0, 1)
    return np.stack([base + 3 * lobe, base + 2.5 * lobe, 1.3 * base + lobe], axis=-1).astype(np.float32)


@pytest.mark.parametrize("layout,size", [("latlong", 1), ("latlong", 16), ("cube", 1), ("cube", 6)])
@pytest.mark.parametrize("probe_shape", [(1, 2), (32, 64), (64, 128)])
def test_white_furnace_exact(layout, size, probe_shape):
    e = irradiance_map(np.ones(probe_shape + (3,), np.float32), "exact", layout=layout, size=size)
    assert e.dtype == np.float32
    assert e.shape == ((size, 2 * size, 3) if layout == "latlong" else (6, size, size, 3))
    np.testing.assert_allclose(e, np.pi, rtol=2e-4)


@pytest.mark.parametrize("source_height", [8, 16, 32])
def test_white_furnace_exact_downsampled(source_height):
    e = exact_irradiance_map(np.ones((128, 256, 3), np.float32), "cube", 8, source_height)
    np.testing.assert_allclose(e, np.pi, rtol=2e-3)


def test_pixel_moments_sum_to_sphere_integrals():
    s2, cs, band, sphi, cphi, dphi = latlong_pixel_moments(16, 32)
    np.testing.assert_allclose(band.sum() * dphi * 32, 4 * np.pi)
    # ∫ ω dω over the sphere is 0; over the upper hemisphere it is (0, π, 0)
    m = np.stack([np.outer(s2, sphi), np.outer(cs, np.full(32, dphi)), -np.outer(s2, cphi)], axis=-1)
    np.testing.assert_allclose(m.sum(axis=(0, 1)), 0, atol=1e-12)
    np.testing.assert_allclose(m[:8].sum(axis=(0, 1)), [0, np.pi, 0], atol=1e-12)


def test_single_pixel_is_summed_exactly_away_from_its_horizon():
    # A patch wholly in front of n contributes L n·∫ω dω exactly (the pixel's first moment).
    h = 32
    probe = np.zeros((h, 2 * h, 3), np.float32)
    probe[9, 20] = 7.0
    s2, cs, band, sphi, cphi, dphi = latlong_pixel_moments(h, 2 * h)
    m = 7.0 * np.array([s2[9] * sphi[20], cs[9] * dphi, -s2[9] * cphi[20]])
    centre = latlong_directions(h)[9, 20]
    n = _random_dirs(400, 1)
    e = exact_irradiance(probe, n)[:, 0]
    front, back = n @ centre > 0.2, n @ centre < -0.2
    np.testing.assert_allclose(e[front], n[front] @ m, rtol=1e-12)
    assert np.all(e[back] == 0)


def test_cosine_lobe_closed_form_exact():
    h = 128
    a = np.array([-0.2, 0.9, 0.38])
    a /= np.linalg.norm(a)
    probe = np.maximum(latlong_directions(h) @ a, 0.0)[..., None].repeat(3, axis=-1).astype(np.float32)
    n = _random_dirs(300, 2)
    gamma = np.arccos(np.clip(n @ a, -1, 1))
    closed = 2.0 / 3.0 * ((np.pi - gamma) * np.cos(gamma) + np.sin(gamma))
    for source_height, tol in ((None, 1e-4), (32, 1e-3), (16, 3e-3)):
        e = exact_irradiance(probe, n, source_height)[:, 0]
        assert np.abs(e - closed).max() < tol * closed.mean(), source_height


def test_fft_path_equals_direct_summation():
    probe = (np.random.default_rng(4).random((32, 64, 3)) ** 4 * 10).astype(np.float32)
    for size in (4, 16, 64):  # output narrower, equal and wider than the source
        fft = exact_irradiance_latlong(probe, size)
        direct = exact_irradiance(probe, latlong_directions(size))
        np.testing.assert_allclose(fft, direct, rtol=1e-5, atol=1e-6 * direct.mean())
    # on a downsampled source both the first-order FFT and the luminance-centroid direct path
    # stay close to the full-resolution sum (they approximate the patch differently)
    full = exact_irradiance(probe, latlong_directions(16))
    for approx in (exact_irradiance_latlong(probe, 16, 8), exact_irradiance(probe, latlong_directions(16), 8)):
        assert np.abs(approx - full).max() < 0.03 * full.mean()


@pytest.mark.parametrize("layout,size", [("latlong", 16), ("latlong", 40), ("cube", 12)])
def test_tiled_summation_equals_the_plain_sum(layout, size):
    # grids go through bounding-cone tile classification; flat direction lists do not
    probe = _sky(64)
    probe[10, 30] = 1e5
    grid = output_directions(layout, size)
    for source_height in (32, 64):
        tiled = exact_irradiance(probe, grid, source_height)
        plain = exact_irradiance(probe, grid.reshape(-1, 3), source_height).reshape(tiled.shape)
        np.testing.assert_allclose(tiled, plain, rtol=1e-12, atol=1e-12 * plain.max())


def test_box_downsample_and_coarsen_preserve_power():
    probe = _sky(64)
    sa = latlong_solid_angles(64)
    for f in (2, 4, 8):
        small = box_downsample_latlong(probe, f)
        np.testing.assert_allclose((small * latlong_solid_angles(64 // f)[..., None]).sum(axis=(0, 1)),
                                   (probe * sa[..., None]).sum(axis=(0, 1)), rtol=1e-6)
    fine = latlong_patches(probe, 32)
    for f in (2, 4):
        a, b = coarsen_patches(fine, f), latlong_patches(probe, 32 // f)
        np.testing.assert_allclose(a.moment, b.moment, atol=1e-12)
        np.testing.assert_allclose(a.directions, b.directions, atol=1e-12)
        np.testing.assert_allclose(a.power.sum(axis=0), (probe * sa[..., None]).sum(axis=(0, 1)), rtol=1e-9)
    with pytest.raises(InputError):
        box_downsample_latlong(probe, 3)


def test_downsampled_source_error_shrinks_with_resolution():
    probe = _sky(128)
    ref = exact_irradiance_map(probe, "latlong", 16)
    errs = [np.abs(exact_irradiance_map(probe, "latlong", 16, h) - ref).max() / ref.mean() for h in (8, 16, 32, 64)]
    assert errs[-1] < 2e-3
    assert all(a > b for a, b in zip(errs, errs[1:])), errs


def test_sun_inside_a_coarse_patch_keeps_its_direction():
    # One 1e6 pixel: on a 16-row source the patch is 11° wide, but its luminance centroid is the sun.
    h = 128
    probe = np.full((h, 2 * h, 3), 0.01, np.float32)
    probe[37, 101] = 1e6
    full = exact_irradiance_map(probe, "latlong", 16)
    coarse = exact_irradiance_map(probe, "latlong", 16, 16)
    assert np.abs(coarse - full).max() < 0.02 * full.max()


def test_black_probe_gives_zero_everywhere():
    black = np.zeros((32, 64, 3), np.float32)
    for method in ("sh", "exact", "auto"):
        for layout in ("latlong", "cube"):
            e = irradiance_map(black, method, layout=layout, size=4)
            assert np.all(e == 0), (method, layout)


def test_two_by_one_probe_works_everywhere():
    probe = np.array([[[1.0, 2.0, 3.0], [4.0, 0.5, 0.0]]], np.float32)
    maps = [irradiance_map(probe, m, layout=lay, size=4) for m in ("sh", "exact", "auto")
            for lay in ("latlong", "cube")]
    for e in maps:
        assert np.all(np.isfinite(e)) and e.min() >= 0
    # total power: the mean of E over the sphere is π × mean radiance (area-weighted)
    e = irradiance_map(probe, "exact", layout="latlong", size=32)
    mean_e = (e * latlong_solid_angles(32)[..., None]).sum(axis=(0, 1)) / (4 * np.pi)
    np.testing.assert_allclose(mean_e, np.pi * probe.mean(axis=(0, 1)), rtol=2e-3)  # two equal-area halves


def test_large_probe_4096x2048_sh_and_downsampled_exact():
    probe = np.empty((2048, 4096, 3), np.float32)
    probe[...] = 1.0
    probe[300:310, 1000:1010] = 5e4
    coeffs_e = compute_irradiance(probe, "sh", size=8)
    assert coeffs_e.seconds < 30 and np.all(np.isfinite(coeffs_e.map))
    e = exact_irradiance_map(probe, "latlong", 8, source_height=32)
    assert e.shape == (8, 16, 3) and np.all(np.isfinite(e)) and e.min() >= np.pi * 0.999


def test_auto_is_close_to_exact_and_says_what_it_chose():
    probe = _sky(128)
    res = compute_irradiance(probe, "auto", size=16, tolerance=0.01)
    ref = exact_irradiance_map(probe, "latlong", 16)
    assert np.abs(res.map - ref).max() <= 0.015 * ref.mean()
    assert res.choice is not None and res.choice.error <= 0.01
    assert "auto chose" in res.describe()
    # a tight tolerance forces a finer (more expensive) choice than a loose one
    loose = choose_method(probe, 0.2)
    tight = choose_method(probe, 1e-3)
    cost = {c.label: c.cost_s for c in loose.candidates}
    assert cost[_label(loose)] <= min(c.cost_s for c in tight.candidates if c.label == _label(tight))
    with pytest.raises(InputError):
        choose_method(probe, 0.0)


def _label(choice):
    return [c for c in choice.candidates if (c.method, c.order, c.source_height) ==
            (choice.method, choice.order, choice.source_height)][0].label


def test_auto_rejects_sh_on_a_sun():
    probe = _sky(64)
    probe[20, 40] = 3e5
    res = compute_irradiance(probe, "auto", size=16)
    assert res.method == "exact"
    sh2 = [c for c in res.choice.candidates if c.method == "sh" and c.order == 2][0]
    assert sh2.error > 0.05


def test_bad_input():
    with pytest.raises(InputError, match="NaN"):
        irradiance_map(np.full((4, 8, 3), np.nan, np.float32), "sh")
    with pytest.raises(InputError, match="method"):
        irradiance_map(np.ones((4, 8, 3), np.float32), "fast")
    with pytest.raises(InputError):
        irradiance_map(np.ones((4, 8, 3), np.float32), "exact", layout="mirrorball")
    with pytest.raises(InputError):
        output_directions("latlong", 0)
    with pytest.raises(InputError):
        irradiance_map(np.ones((4, 8), np.float32), "exact")


@pytest.mark.parametrize(
    "call",
    [
        lambda p: compute_irradiance(p, "sh", size=4),
        lambda p: compute_irradiance(p, "exact", size=4),
        lambda p: compute_irradiance(p, "auto", size=4),
        lambda p: exact_irradiance_map(p, "cube", 4),
        lambda p: exact_irradiance_latlong(p, 4),
        lambda p: latlong_patches(p, 8),
        lambda p: choose_method(p),
        lambda p: box_downsample_latlong(p, 2),
    ],
)
def test_every_entry_refuses_nan_and_inf_and_scans_once(call, monkeypatch):
    import relightviewer.validate as V

    bad = _sky(16)
    bad[3, 5, 2] = np.inf
    bad[4, 5, 0] = np.nan
    with pytest.raises(InputError, match=r"probe: 2 non-finite values \(NaN or inf\)"):
        call(bad)
    scans = []
    real = V._count_nonfinite
    monkeypatch.setattr(V, "_count_nonfinite", lambda a: scans.append(a.shape) or real(a))
    call(_sky(16))
    # the probe once (SH coefficient checks on (K, 3) arrays along the way cost nothing)
    assert [s for s in scans if len(s) == 3] == [(16, 32, 3)]


def test_integer_and_float16_probes_are_radiance_values():
    sky = _sky(16) * 40
    want = compute_irradiance(sky.round(), "exact", size=4).map
    for probe in (sky.round().astype(np.uint16), sky.round().astype(np.int32)):
        np.testing.assert_allclose(compute_irradiance(probe, "exact", size=4).map, want, rtol=1e-6)
    half = _sky(16).astype(np.float16)
    np.testing.assert_allclose(irradiance_map(half, "sh", size=4),
                               irradiance_map(half.astype(np.float32), "sh", size=4), rtol=1e-6)
    with pytest.raises(InputError, match="probe must hold real numbers"):
        irradiance_map(_sky(16) > 1, "sh")


def test_cube_directions_match_output_directions():
    np.testing.assert_array_equal(output_directions("cube", 3), cube_directions(3))


def test_uneven_patches_equal_the_box_sums_where_a_factor_exists():
    from relightviewer.diffuse.exact import uneven_latlong_patches

    probe = _sky(128)
    even, uneven = latlong_patches(probe, 32), uneven_latlong_patches(probe, 32, 64, rows_per_chunk=7)
    assert np.allclose(uneven.moment, even.moment, rtol=1e-12, atol=1e-15)
    assert np.allclose(uneven.power, even.power, rtol=1e-12, atol=1e-15)
    with pytest.raises(InputError, match="uneven patch grid"):
        uneven_latlong_patches(probe, 200, 64)


def test_auto_measures_exact_candidates_when_no_box_factor_reaches_them():
    """67 rows (a prime): no integer box factor gives 8–32 rows, as for 2896 = 16·181.  Before,
    auto measured no exact candidate and summed every pixel exactly (a 5792×2896 probe: 517 s,
    12.8 GB)."""
    h = 67
    probe = np.ones((h, 2 * h, 3), np.float32)
    probe[20:22, 50:52] = 5e4  # a sun: SH cannot hold it
    choice = choose_method(probe)
    measured = [c for c in choice.candidates if c.method == "exact" and c.measured]
    assert measured, "no exact candidate was measured"
    assert choice.method == "exact" and choice.source_height is not None and choice.source_height <= 64
    res = compute_irradiance(probe, "auto", size=16)
    ref = exact_irradiance_map(probe, "latlong", 16)
    assert np.abs(res.map - ref).max() <= 0.01 * ref.mean()
