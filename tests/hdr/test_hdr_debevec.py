"""Debevec & Malik response recovery and merge: physics round trips, solvers, extremes, bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hdr_helpers import median_rel_error, scene

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.hdr import (
    HdrWarning,
    as_stack,
    merge_exposures,
    merge_weights,
    recover_response,
)
from relightviewer.hdr.debevec1997 import solve_response_debevec
from relightviewer.hdr.sampling import gather_samples, select_samples
from relightviewer.hdr.synthetic import bracket_times, make_stack, true_response
from relightviewer.hdr.weights import hat_weights


@pytest.fixture(scope="module")
def radiance():
    return scene(72, 96)


@pytest.fixture(scope="module", params=["gamma", "s-curve", "film"])
def stack(request, radiance):
    return make_stack(radiance, bracket_times(radiance, 10, 1.0), request.param, seed=3)


def _wrms(g, g_true):
    """Hat-weighted RMS of ln-response error after removing each channel's constant."""
    w = hat_weights(g.shape[0])[:, None]
    d = g - g_true
    d = d - (w * d).sum(0) / w.sum()
    return float(np.sqrt((w * d * d).sum() / (3 * w.sum())))


def test_round_trip_within_tolerance(stack):
    """Stated tolerance: median relative error ≤ 2.5 % after one scale per channel, and within 1.3× of
    the merge with the exact curve (same weighting): the floor 8-bit quantisation and 1 % noise leave."""
    res = merge_exposures(stack.codes, stack.times)
    floor = merge_exposures(stack.codes, stack.times, response=stack.true)
    err = median_rel_error(res.radiance, stack.radiance)
    err_floor = median_rel_error(floor.radiance, stack.radiance)
    assert err <= 0.025
    assert err <= 1.3 * err_floor
    assert res.radiance.dtype == np.float32 and np.all(np.isfinite(res.radiance)) and np.all(res.radiance > 0)
    assert res.response.monotonicity().is_monotone
    assert _wrms(res.response.g, stack.true.g) < 0.12


def test_noise_weights_beat_hat_weights(stack):
    """The estimated inverse-variance weights lower the error versus Debevec's hat on the same curve."""
    hat = merge_exposures(stack.codes, stack.times, response=stack.true, weights="hat")
    noise = merge_exposures(stack.codes, stack.times, response=stack.true)
    assert median_rel_error(noise.radiance, stack.radiance) < median_rel_error(hat.radiance, stack.radiance)


def test_noise_free_curve_matches_truth(radiance):
    st = make_stack(radiance, bracket_times(radiance, 12, 0.5), "s-curve", shot_noise=0, read_noise=0)
    curve = recover_response(st.codes, st.times, n_samples=3000)
    assert _wrms(curve.g, st.true.g) < 0.03


def test_solvers_agree(stack):
    s = as_stack(stack.codes, stack.times)
    ys, xs = select_samples(s.codes, 300)
    samples = gather_samples(s.codes, ys, xs)
    lt = np.log(s.times)
    g_schur, info = solve_response_debevec(samples, lt, 256, 10.0, solver="schur")
    g_sp, _ = solve_response_debevec(samples, lt, 256, 10.0, solver="spsolve")
    g_lsqr, _ = solve_response_debevec(samples, lt, 256, 10.0, solver="lsqr")
    assert np.allclose(g_schur, g_sp, atol=1e-7)
    assert np.allclose(g_schur, g_lsqr, atol=2e-3)
    assert np.allclose(g_schur[128], 0.0, atol=1e-9)  # neutral anchor
    assert all(u > 0 for u in info["samples_used"])


def test_merge_independent_of_chunk_size(stack):
    curve = stack.true
    a = merge_exposures(stack.codes, stack.times, response=curve, weights="hat")
    b = merge_exposures(stack.codes, stack.times, response=curve, weights="hat", chunk_pixels=50)
    assert np.array_equal(a.radiance, b.radiance)


def test_merge_formula_matches_direct_sum(radiance):
    """The LUT merge equals Σ w (g − ln t) / Σ w evaluated directly."""
    st = make_stack(radiance[:16, :16], bracket_times(radiance, 5, 2.0), "gamma", seed=1)
    curve = true_response("gamma")
    w = hat_weights(256)
    res = merge_exposures(st.codes, st.times, response=curve, weights="hat")
    Z = np.stack(st.codes).astype(np.intp)
    num = (w[Z] * (curve.g[Z, 0] - np.log(st.times)[:, None, None, None])).sum(0)
    den = w[Z].sum(0)
    ok = den > 0
    assert np.allclose(res.radiance[ok], np.exp(num[ok] / den[ok]), rtol=1e-5)


def test_colour_cast_removed_by_neutral_balance_and_grey_patch():
    h, w = 64, 96
    rad = scene(h, w, seed=5)
    rad[8:24, 8:24] = 0.7  # a grey card
    st = make_stack(rad, bracket_times(rad, 9, 1.0), "gamma", gains=(1.4, 1.0, 0.6), seed=2)
    res = merge_exposures(st.codes, st.times, grey_patch=(8, 8, 24, 24))
    card = res.radiance[10:22, 10:22].reshape(-1, 3).mean(0)
    assert np.allclose(card / card[1], 1.0, atol=0.01)
    # the neutral default (equal codes are grey) keeps the sensor's cast: the card shows the gains
    res0 = merge_exposures(st.codes, st.times)
    card0 = res0.radiance[10:22, 10:22].reshape(-1, 3).mean(0)
    assert np.allclose(card0 / card0[1], [1.4, 1.0, 0.6], rtol=0.03)
    # a curve balanced by explicit gains scales the radiance exactly
    g2 = res.response.balanced((2.0, 1.0, 0.5))
    res2 = merge_exposures(st.codes, st.times, response=g2, weights="hat")
    res1 = merge_exposures(st.codes, st.times, response=res.response, weights="hat")
    assert np.allclose(res2.radiance / res1.radiance, [2.0, 1.0, 0.5], rtol=1e-4)


def test_key_colour_pixels_do_not_contribute(stack):
    """Pure blue (0,0,255) has zero weight in every channel: those pixels merge as if that exposure were absent."""
    codes = [c.copy() for c in stack.codes]
    codes[4][10:20, 10:30] = (0, 0, 255)
    curve = stack.true
    a = merge_exposures(codes, stack.times, response=curve, weights="hat")
    keep = [i for i in range(len(codes)) if i != 4]
    b = merge_exposures([codes[i] for i in keep], stack.times[keep], response=curve, weights="hat")
    assert np.allclose(a.radiance[10:20, 10:30], b.radiance[10:20, 10:30], rtol=1e-6)
    ys, xs = select_samples(codes, 100000, exclude_color=(0, 0, 255))
    assert not np.any((ys >= 10) & (ys < 20) & (xs >= 10) & (xs < 30))


def test_mask_excludes_samples(stack):
    mask = np.zeros(stack.codes[0].shape[:2], bool)
    mask[:, :48] = True
    ys, xs = select_samples(stack.codes, 100000, mask=mask)
    assert ys.size > 0 and np.all(xs >= 48)


def test_samples_cover_brightness_and_prefer_flat(stack):
    ys, xs = select_samples(stack.codes, 200, n_levels=20)
    samples = gather_samples(stack.codes, ys, xs)
    mid = samples[:, len(stack.codes) // 2, 1]
    # codes of the middle exposure cover most of the range, not one cluster
    assert np.percentile(mid, 90) - np.percentile(mid, 10) > 120
    assert ys.size == 200 and len(set(zip(ys.tolist(), xs.tolist()))) == 200


def test_extreme_times_and_16_exposures():
    rad = scene(48, 64, dynamic_range=1e7)
    times = np.geomspace(1 / 8000, 30, 16)
    st = make_stack(rad, times, "gamma", seed=4)
    res = merge_exposures(st.codes, st.times)
    assert np.all(np.isfinite(res.radiance)) and np.all(res.radiance > 0)
    assert median_rel_error(res.radiance, st.radiance) < 0.03
    assert res.response.monotonicity().is_monotone


def test_two_exposures(radiance):
    st = make_stack(radiance, [1 / 30, 1 / 2], "gamma", seed=1)
    res = merge_exposures(st.codes, st.times, response=st.true)
    assert np.all(np.isfinite(res.radiance)) and np.all(res.radiance > 0)
    curve = recover_response(st.codes, st.times)
    assert np.all(np.isfinite(curve.g))


def test_saturated_and_black_everywhere_are_counted_not_nan():
    h, w = 20, 30
    rad = np.full((h, w, 3), 1.0)
    rad[:, :10] = 1e6  # far beyond the shortest exposure
    rad[:, 20:] = 1e-9  # below the longest exposure's first code
    st = make_stack(rad, [1 / 100, 1 / 10, 1.0], "gamma", shot_noise=0, read_noise=0)
    res = merge_exposures(st.codes, st.times, response=true_response("gamma"), weights="hat")
    assert np.all(np.isfinite(res.radiance)) and np.all(res.radiance > 0)
    assert res.saturated == h * 10
    assert res.black == h * 10
    g = true_response("gamma").g
    assert np.allclose(res.radiance[:, :10], np.exp(g[255] - np.log(1 / 100)), rtol=1e-5)
    assert np.allclose(res.radiance[:, 20:], np.exp(g[0] - np.log(1.0)), rtol=1e-5)
    # a stack saturated everywhere cannot teach a response
    full = [np.full((8, 8, 3), 255, np.uint8)] * 3
    with pytest.raises(InputError, match="no usable pixels"):
        recover_response(full, [1, 2, 4])
    out = merge_exposures(full, [1, 2, 4], response=true_response("gamma"), weights="hat")
    assert out.saturated == 64 and np.all(np.isfinite(out.radiance))


def test_noisy_stack_stays_monotone(radiance):
    st = make_stack(radiance, bracket_times(radiance, 8, 1.0), "gamma", shot_noise=0.05, read_noise=0.01, seed=9)
    res = merge_exposures(st.codes, st.times)
    assert res.response.monotonicity().is_monotone
    assert np.all(np.isfinite(res.radiance))
    assert median_rel_error(res.radiance, st.radiance) < 0.06


def test_sixteen_bit_binned(radiance):
    st = make_stack(radiance, bracket_times(radiance, 6, 2.0), "gamma", bit_depth=16, seed=2)
    res = merge_exposures(st.codes, st.times, n_bins=512)
    assert res.response.bit_depth == 16 and res.response.n_codes == 512
    assert res.response.z[0] == 63.5
    assert median_rel_error(res.radiance, st.radiance) < 0.02
    assert merge_weights(as_stack(st.codes, st.times), res.response).shape == (65536, 3)


def test_robertson_round_trip(stack):
    res = merge_exposures(stack.codes, stack.times, method="robertson2003")
    assert res.response.method == "robertson2003"
    # its Gaussian certainty ignores how steep the film curve's shoulder is: looser there
    assert median_rel_error(res.radiance, stack.radiance) < (0.1 if stack.curve == "film" else 0.02)
    assert np.all(np.isfinite(res.radiance)) and np.all(res.radiance > 0)
    assert all(res.response.info["converged"])


def test_bad_input_errors(radiance):
    st = make_stack(radiance, [0.1, 0.2, 0.4], "gamma")
    c = st.codes
    with pytest.raises(ShapeMismatchError, match="size"):
        as_stack([c[0], c[1][:-1]], [0.1, 0.2])
    with pytest.raises(ShapeMismatchError, match="channel"):
        as_stack([c[0], c[1][..., 0]], [0.1, 0.2])
    with pytest.raises(ShapeMismatchError, match="16-bit"):
        as_stack([c[0], c[1].astype(np.uint16) * 257], [0.1, 0.2])
    with pytest.raises(InputError, match="at least two"):
        merge_exposures([c[0]], [0.1])
    with pytest.raises(InputError, match="positive"):
        as_stack(c, [0.1, -0.2, 0.4])
    with pytest.raises(InputError, match="3 images"):
        as_stack(c, [0.1, 0.2])
    with pytest.raises(InputError, match="integer codes"):
        as_stack([x.astype(np.float32) for x in c], [0.1, 0.2, 0.4])
    with pytest.raises(InputError, match="EXIF"):
        as_stack(c, None)
    with pytest.raises(InputError, match="unknown HDR method"):
        merge_exposures(c, [0.1, 0.2, 0.4], method="mitsunaga")
    with pytest.raises(ShapeMismatchError, match="16-bit"):
        merge_exposures(c, [0.1, 0.2, 0.4], response=true_response("gamma", 16))
    # the synthetic camera takes radiance under the one array policy (relightviewer.validate)
    bad = np.array(radiance, np.float64)
    bad[0, 0, 1] = np.nan
    with pytest.raises(InputError, match=r"radiance: 1 non-finite value \(NaN or inf\)"):
        make_stack(bad, [0.1, 0.2])
    with pytest.raises(InputError, match="radiance must be non-negative"):
        make_stack(-np.ones((4, 4, 3)), [0.1, 0.2])
    with pytest.raises(ShapeMismatchError, match=r"radiance must be an \(H, W, 3\) image"):
        make_stack(np.ones((4, 4)), [0.1, 0.2])


def test_wrong_time_order_warns(radiance):
    st = make_stack(radiance, [0.1, 0.2, 0.4], "gamma")
    with pytest.warns(HdrWarning, match="darker"):
        as_stack(st.codes, [0.4, 0.2, 0.1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        as_stack(st.codes, st.times)
    with pytest.warns(HdrWarning, match="share the exposure time"):
        as_stack(st.codes, [0.1, 0.2, 0.2], check_order=False)


@pytest.mark.parametrize("shape", [(1, 1), (2, 1), (1, 5)])
def test_tiny_images(shape):
    rad = np.random.default_rng(0).random((*shape, 3)) + 0.1
    st = make_stack(rad, [0.1, 0.5, 2.0], "gamma")
    res = merge_exposures(st.codes, st.times)
    assert res.radiance.shape == (*shape, 3)
    assert np.all(np.isfinite(res.radiance)) and np.all(res.radiance > 0)
