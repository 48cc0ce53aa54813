"""Film-like S-curves through wide brackets (issue 16 part 1): the bracket-spaced default smoothness
and the leave-one-out noise weights, on a small synthetic stack."""

from __future__ import annotations

import numpy as np
import pytest
from hdr_helpers import median_rel_error, scene

from relightviewer.errors import InputError
from relightviewer.hdr import as_stack, merge_exposures
from relightviewer.hdr.debevec1997 import auto_smoothness, solve_response_debevec
from relightviewer.hdr.response import ResponseCurve
from relightviewer.hdr.weights import camera_model_variance, noise_weights


def _logistic_stack(n=3, stops=2.0, seed=4):
    """The tests' 96×128 scene over ~14 stops (median near 1) seen through a logistic in ln exposure
    (ends at ±3.3: toe and shoulder slopes 0.15× the mid-tone slope), 8 bit, 1 % shot + 0.2 % read noise."""
    rng = np.random.default_rng(seed)
    rad = scene(96, 128, seed=seed, dynamic_range=2.0**14)
    rad = rad / np.median(rad)
    k = 7.0 / (8.0 * np.log(2.0))
    s_lo, s_hi = 1 / (1 + np.exp(3.3)), 1 / (1 + np.exp(-3.3))
    times = 2.0 ** (stops * (np.arange(n)[::-1] - (n - 1) / 2))
    codes = []
    for t in times:
        x = rad * t
        x = np.maximum(x + np.sqrt(1e-4 * x + 4e-6) * rng.standard_normal(x.shape), 1e-300)
        y = (1 / (1 + np.exp(np.clip(-k * np.log(x), -50, 50))) - s_lo) / (s_hi - s_lo)
        codes.append(np.clip(np.rint(y * 255), 0, 255).astype(np.uint8))
    z = np.clip(np.arange(256.0), 0.25, 254.75) / 255
    v = s_lo + z * (s_hi - s_lo)
    g = np.log(v / (1 - v)) / k
    return as_stack(codes, times), rad, ResponseCurve(np.arange(256.0), g, 8, "synthetic:logistic")


@pytest.fixture(scope="module")
def wide():
    return _logistic_stack()


@pytest.fixture(scope="module")
def wide5():
    return _logistic_stack(n=5)


def test_auto_smoothness_follows_the_bracket_spacing():
    assert auto_smoothness(np.log([8.0, 4.0, 2.0, 1.0])) == pytest.approx(45.0)
    assert auto_smoothness(np.log([1.0, 4.0, 16.0])) == pytest.approx(45.0 * 2**1.6)
    assert auto_smoothness(np.log([1.0, 1.0])) == pytest.approx(45.0)  # one distinct time
    assert auto_smoothness(np.log([1.0, 2.0**40])) == pytest.approx(45.0 * 4**1.6)  # clamped
    with pytest.raises(InputError, match="auto"):
        solve_response_debevec(np.zeros((4, 2, 3), np.uint8), np.log([1.0, 2.0]), smoothness="lots")


def test_wide_bracket_merge_near_the_true_curve_floor(wide):
    """3 × 2 EV: the default (λ 136 from the spacing, reweighted) is within 1.3× of the true curve's
    merge (1.15× here); the old fixed λ = 10 with the hat-weighted fit was at 2.1×."""
    stack, rad, true = wide
    res = merge_exposures(stack)
    assert res.response.info["smoothness"][1] == pytest.approx(45.0 * 2**1.6)
    err = median_rel_error(res.radiance, rad)
    floor = median_rel_error(merge_exposures(stack, response=true).radiance, rad)
    ys, xs = np.mgrid[0:96:2, 0:96:2]
    samples = np.stack([c[ys.ravel(), xs.ravel()] for c in stack.codes], axis=1)
    g_old, _ = solve_response_debevec(samples, np.log(stack.times), smoothness=10.0, monotone=True, reweight=False)
    old = median_rel_error(merge_exposures(stack, response=ResponseCurve(np.arange(256.0), g_old)).radiance, rad)
    assert err <= 1.3 * floor
    assert old > 1.5 * err


def test_leave_one_out_weights_match_the_noise_model(wide5):
    """With the true curve, the estimated weights merge as well as the camera model's inverse
    variances (shot + read noise over x², quantisation g'²/12), and like them they trust the
    clean shoulder more than the mid tones (5 × 2 EV; a residual that includes the estimate
    itself, its partners' noise charged to it, does neither)."""
    stack, rad, true = wide5
    g = true.g
    model = np.where(np.arange(256)[:, None] % 255 == 0, 0.0, 1.0 / _model_variance(g))
    e_model = median_rel_error(merge_exposures(stack, response=true, weights=model).radiance, rad)
    e_noise = median_rel_error(merge_exposures(stack, response=true).radiance, rad)
    e_hat = median_rel_error(merge_exposures(stack, response=true, weights="hat").radiance, rad)
    assert e_noise <= 1.12 * e_model  # 1.00x here (1.08x with the leave-one-out estimate alone)
    assert e_noise < 0.95 * e_hat  # 0.89x here
    ys, xs = np.mgrid[0:96:2, 0:96:2]
    samples = np.stack([c[ys.ravel(), xs.ravel()] for c in stack.codes], axis=1)
    w = noise_weights(samples, g, np.log(stack.times))
    assert np.all(w[215:235].mean(axis=0) > w[120:136].mean(axis=0))


def test_reweighted_fit_is_closer_to_the_floor(wide):
    """The second solve (data rows weighted by the noise estimate^(1/2)) beats the hat-weighted
    one on the wide-bracket S-curve, and both give a monotone curve (with Debevec's g'' = 0 prior:
    the parametric centre, the default, leaves the reweighting less to gain here)."""
    stack, rad, true = wide
    ys, xs = np.mgrid[1:95:2, 1:95:2]
    samples = np.stack([c[ys.ravel(), xs.ravel()] for c in stack.codes], axis=1)
    lt = np.log(stack.times)
    errs = []
    for reweight in (True, False):
        g, info = solve_response_debevec(samples, lt, smoothness="auto", monotone=True, reweight=reweight,
                                         centre="zero")
        assert info["reweighted"] is reweight
        curve = ResponseCurve(np.arange(256.0), g)
        assert curve.monotonicity().is_monotone
        errs.append(median_rel_error(merge_exposures(stack, response=curve).radiance, rad))
    assert errs[0] < 0.95 * errs[1]


def test_reweight_only_for_wide_8_bit_brackets():
    """1-EV brackets and binned 16-bit fits are solved once (the second solve costs 15-25 % of a
    merge there for <= 5 % of the error)."""
    rng = np.random.default_rng(1)
    samples = rng.integers(1, 255, (400, 4, 3))
    for log_times, n, expected in ((np.log([1.0, 2.0, 4.0, 8.0]), 256, False),
                                   (np.log([1.0, 4.0, 16.0, 64.0]), 256, True),
                                   (np.log([1.0, 4.0, 16.0, 64.0]), 1024, False)):
        _, info = solve_response_debevec(samples * (n // 256), log_times, n_codes=n)
        assert info["reweighted"] is expected


def _samples_of(stack, step=2):
    ys, xs = np.mgrid[0:96:step, 0:128:step]
    return np.stack([c[ys.ravel(), xs.ravel()] for c in stack.codes], axis=1)


def _model_variance(g):
    """The tests' camera: 1 % shot + 0.2 % read noise over x², and rounding g'²/12."""
    x = np.exp(g)
    return (1e-4 * x + 4e-6) / x**2 + np.gradient(g, axis=0) ** 2 / 12


def test_camera_model_fit_recovers_the_noise(wide5):
    """Fitted to the pairwise differences of the samples' estimates, the camera model's variance is
    within 12 % of the true one over the mid codes (5 × 2 EV, true curve), also when the curve is
    0.3 wrong near white (codes outside the fit's margin)."""
    stack, _, true = wide5
    samples = _samples_of(stack)
    lt = np.log(stack.times)
    truth = _model_variance(true.g)
    bent = true.g.copy()
    bent[243:] -= 0.3 * np.linspace(0.0, 1.0, 13)[:, None]
    for g in (true.g, bent):
        for c in range(3):
            var = camera_model_variance(samples[:, :, c], g[:, c], lt)
            ratio = var[20:236] / truth[20:236, c]
            assert 0.88 < ratio.min() and ratio.max() < 1.12, (c, ratio.min(), ratio.max())
    assert camera_model_variance(np.full((4, 5), 255), true.g[:, 0], lt) is None  # nothing inside the margin


def test_camera_model_bound_lowers_the_merge_error(wide5):
    """5 × 2 EV with the true curve: the leave-one-out estimate alone mixes several codes'
    variances per pixel and mis-weights the mid tones; bounded by the fitted camera model the
    merge error drops (0.90x here) to that of the model's exact inverse variances (1.00x)."""
    stack, rad, true = wide5
    samples = _samples_of(stack)
    lt = np.log(stack.times)
    errs = {}
    for name, w in (("loo", noise_weights(samples, true.g, lt, camera_model=False)),
                    ("bounded", noise_weights(samples, true.g, lt)),
                    ("model", np.where(np.arange(256)[:, None] % 255 == 0, 0.0, 1.0 / _model_variance(true.g)))):
        errs[name] = median_rel_error(merge_exposures(stack, response=true, weights=w).radiance, rad)
    assert errs["bounded"] < 0.95 * errs["loo"], errs
    assert errs["bounded"] < 1.02 * errs["model"], errs
