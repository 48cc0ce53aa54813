"""Blends of probes, SH coefficients and diffuse probes; linearity against recomputation."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse.exact import exact_irradiance_map
from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_irradiance_map, sh_project
from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.imageio import read_image
from relightviewer.lighting import blend_irradiance, blend_irradiance_maps, blend_probes, check_weight
from relightviewer.probe.convert import convert_probe, probe_power
from relightviewer.probe.layouts import latlong_directions


def sky(height: int, sun_pixel=None, sun_value=2e5, tint=(0.3, 0.5, 0.9), seed=0) -> np.ndarray:
    """Smooth sky gradient over a darker ground, optionally with a one-pixel sun."""
    d = latlong_directions(height)
    up = d[..., 1:2]
    rng = np.random.default_rng(seed)
    base = np.where(up > 0, 0.5 + 0.5 * up, 0.1) * np.asarray(tint)
    base = base * (1.0 + 0.2 * rng.random(base.shape[:2] + (1,)))
    out = base.astype(np.float32)
    if sun_pixel is not None:
        out[sun_pixel] = sun_value
    return out


@pytest.mark.parametrize("bad", [-0.1, 1.0001, float("nan"), float("inf"), "0.5", None, True])
def test_bad_weights_are_refused(bad):
    with pytest.raises(InputError, match="weight"):
        check_weight(bad)
    with pytest.raises(InputError, match="weight"):
        blend_probes(sky(8), sky(8), bad)


def test_endpoints_are_the_inputs_exactly_and_the_middle_is_the_mean():
    a, b = sky(16, (3, 5)), sky(16, seed=1)
    assert np.array_equal(blend_probes(a, b, 0.0), a)
    assert np.array_equal(blend_probes(a, b, 1), b)
    mid = blend_probes(a, b, 0.5)
    assert mid.dtype == np.float32
    np.testing.assert_allclose(mid, 0.5 * (a.astype(np.float64) + b), rtol=1e-7)
    assert mid[3, 5, 0] > 65504  # a sun stays above the float16 range


def test_mismatched_layouts_and_bad_pixels_are_clear_errors():
    ll = sky(8)
    cube = np.ones((6, 4, 4, 3), np.float32)
    with pytest.raises(ShapeMismatchError, match="probe B must be a lat-long"):
        blend_probes(ll, cube, 0.5)
    with pytest.raises(ShapeMismatchError, match="probe A must be a cube"):
        blend_probes(ll, cube, 0.5, layout="cube")
    with pytest.raises(ShapeMismatchError, match="lat-long"):
        blend_probes(np.ones((8, 12, 3), np.float32), ll, 0.5)
    with pytest.raises(InputError, match="layout"):
        blend_probes(ll, ll, 0.5, layout="angular")
    bad = ll.copy()
    bad[2, 2, 1] = np.nan
    with pytest.raises(InputError, match=r"probe B: 1 non-finite value \(NaN or inf\)"):
        blend_probes(ll, bad, 0.5)
    with pytest.raises(InputError, match="probe B must hold real numbers"):
        blend_probes(ll, ll > 0.5, 0.5)
    with pytest.raises(InputError, match="irradiance map A: 1 non-finite value"):
        blend_irradiance_maps(bad, ll, 0.5)
    with pytest.raises(ShapeMismatchError, match="different orders"):
        blend_irradiance(np.ones((9, 3)), np.ones((16, 3)), 0.5)
    with pytest.raises(ShapeMismatchError):
        blend_irradiance(np.ones((8, 3)), np.ones((8, 3)), 0.5)


def test_integer_probes_are_blended_as_values():
    """One dtype policy (relightviewer.validate): integer radiance is radiance, not codes to rescale."""
    ll = sky(8)
    codes = (ll * 100).astype(np.uint8)
    out = blend_probes(ll, codes, 0.5)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, 0.5 * ll.astype(np.float64) + 0.5 * codes, rtol=1e-6)
    assert np.array_equal(blend_probes(ll, codes, 1.0), codes.astype(np.float32))


def test_nan_scan_runs_once_per_probe_even_when_resampling(monkeypatch):
    import relightviewer.validate as V

    scans = []
    real = V._count_nonfinite
    monkeypatch.setattr(V, "_count_nonfinite", lambda a: scans.append(a.shape) or real(a))
    blend_probes(sky(32, (10, 40)), sky(16), 0.3)
    assert scans == [(32, 64, 3), (16, 32, 3)]


def test_different_sizes_are_resampled_to_the_larger_conserving_power():
    a = sky(32, (10, 40))
    b = sky(16, (4, 7), seed=2)
    out = blend_probes(a, b, 0.3)
    assert out.shape == a.shape
    want = 0.7 * probe_power(a, "latlong") + 0.3 * probe_power(b, "latlong")
    np.testing.assert_allclose(probe_power(out, "latlong"), want, rtol=1e-4)
    # the order of the arguments does not matter for the size
    assert blend_probes(b, a, 0.7).shape == a.shape


def test_cube_blend():
    a = convert_probe(sky(16, (3, 9)), "latlong", "cube", size=8)
    b = convert_probe(sky(16, seed=3), "latlong", "cube", size=8)
    out = blend_probes(a, b, 0.25, layout="cube")
    np.testing.assert_allclose(out, 0.75 * a.astype(np.float64) + 0.25 * b, rtol=1e-6)


@pytest.mark.parametrize("weight", [0.1, 0.5, 0.83])
def test_sh_of_the_blend_is_the_blend_of_the_sh(weight):
    a, b = sky(32, (9, 21)), sky(32, (20, 50), sun_value=3e4, tint=(0.9, 0.8, 0.7), seed=4)
    direct = sh_project(blend_probes(a, b, weight), 4)
    blended = blend_irradiance(sh_project(a, 4), sh_project(b, 4), weight)
    scale = np.abs(direct).max()
    np.testing.assert_allclose(blended, direct, rtol=0, atol=1e-6 * scale)  # float32 rounding of the blend
    # irradiance coefficients with a fixed window are just as linear
    ea, eb = sh_irradiance_coeffs(sh_project(a, 4), "hann"), sh_irradiance_coeffs(sh_project(b, 4), "hann")
    np.testing.assert_allclose(blend_irradiance(ea, eb, weight), sh_irradiance_coeffs(direct, "hann"),
                               rtol=0, atol=1e-6 * np.abs(ea).max())


@pytest.mark.parametrize("layout", ["latlong", "cube"])
def test_exact_diffuse_of_the_blend_is_the_blend_of_the_exact_diffuse(layout):
    a, b = sky(32, (9, 21)), sky(32, seed=5, tint=(0.8, 0.8, 0.8))
    w = 0.37
    direct = exact_irradiance_map(blend_probes(a, b, w), layout, 6)
    blended = blend_irradiance_maps(exact_irradiance_map(a, layout, 6), exact_irradiance_map(b, layout, 6), w,
                                    layout=layout)
    np.testing.assert_allclose(blended, direct, rtol=2e-6)


def test_clamped_sh_maps_are_not_linear_so_blend_the_coefficients():
    """A sun rings the order-2 series negative; max(0, ·) then breaks linearity of the maps."""
    a = np.full((32, 64, 3), 0.01, np.float32)
    a[8, 16] = 1e5  # a sun over a nearly black sky: strongly negative lobes
    b = np.ones((32, 64, 3), np.float32)
    w = 0.5
    ma = sh_irradiance_map(sh_irradiance_coeffs(sh_project(a)), "latlong", 16)
    mb = sh_irradiance_map(sh_irradiance_coeffs(sh_project(b)), "latlong", 16)
    truth = sh_irradiance_map(sh_irradiance_coeffs(sh_project(blend_probes(a, b, w))), "latlong", 16)
    assert (ma == 0).any()  # clamped somewhere
    naive = blend_irradiance_maps(ma, mb, w)
    # where A's series is clamped, the naive blend keeps all of B's half while the true series dips below it
    assert np.abs(naive - truth).max() > 0.5 * w * mb.mean()
    coeffs = blend_irradiance(sh_project(a), sh_project(b), w)
    np.testing.assert_allclose(sh_irradiance_map(sh_irradiance_coeffs(coeffs), "latlong", 16), truth,
                               rtol=1e-5, atol=1e-6 * truth.max())
    unclamped = (ma > 0) & (mb > 0) & (truth > 0)
    np.testing.assert_allclose(naive[unclamped], truth[unclamped], rtol=1e-4)


def test_real_probes_blend_linearly(probe_files):
    files = {p.stem: p for p in probe_files}
    a = read_image(files["rooitou_park_1k"])
    b = read_image(files["forest_slope_1k"])
    w = 0.6
    direct = exact_irradiance_map(blend_probes(a, b, w), "latlong", 8)
    blended = blend_irradiance_maps(exact_irradiance_map(a, "latlong", 8), exact_irradiance_map(b, "latlong", 8), w)
    np.testing.assert_allclose(blended, direct, rtol=1e-5)
    np.testing.assert_allclose(blend_irradiance(sh_project(a), sh_project(b), w), sh_project(blend_probes(a, b, w)),
                               rtol=0, atol=1e-6 * np.abs(sh_project(a)).max())
