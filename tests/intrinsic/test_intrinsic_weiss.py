"""Weiss (2001) on synthetic ground truth (I_t = R · L_t), robustness, extremes and options."""

import numpy as np
import pytest

from relightviewer.errors import CancelledError, InputError, ShapeMismatchError
from relightviewer.intrinsic import (
    NORMALIZATIONS,
    estimate_reflectance,
    lmse,
    synthetic_wall,
)
from relightviewer.intrinsic.weiss2001 import LUMINANCE_WEIGHTS, masked_median


@pytest.fixture(scope="module")
def wall():
    return synthetic_wall(96, 128, n_images=20, seed=4)


@pytest.fixture(scope="module")
def noisy_wall():
    return synthetic_wall(120, 160, n_images=26, seed=5, noise=0.01)


def _scale_free_close(a, b, tol):
    """max |log a - log b - c| over pixels and channels, per-channel constant c removed."""
    d = np.log(a.astype(np.float64)) - np.log(b.astype(np.float64))
    d -= d.reshape(-1, d.shape[-1]).mean(axis=0)
    return float(np.abs(d).max()) <= tol


def test_masked_median_matches_nanmedian():
    rng = np.random.default_rng(0)
    for n in (1, 2, 5, 26):
        v = rng.standard_normal((n, 40, 7)).astype(np.float32)
        v[rng.random(v.shape) < 0.3] = np.nan
        v[:, 0, 0] = np.nan  # an all-invalid lane
        with np.errstate(all="ignore"), pytest.warns(RuntimeWarning):
            ref = np.nanmedian(v, axis=0)
        ref_count = np.sum(~np.isnan(v), axis=0)
        med, count = masked_median(v.copy())
        np.testing.assert_array_equal(count, ref_count)
        np.testing.assert_allclose(med[count > 0], ref[count > 0], rtol=1e-6)
        assert np.all(med[count == 0] == 0)


def test_noise_free_sequence_recovers_albedo_up_to_scale(wall):
    res = estimate_reflectance(wall.images)
    assert res.reflectance.dtype == np.float32 and res.reflectance.shape == wall.albedo.shape
    # Piecewise-constant illumination with moving edges: the medians are exact.
    assert lmse(wall.albedo, res.reflectance) < 1e-8
    assert _scale_free_close(res.reflectance, wall.albedo, 1e-4)


def test_lmse_far_below_naive_baselines(noisy_wall):
    seq = noisy_wall
    weiss = lmse(seq.albedo, estimate_reflectance(seq.images).reflectance)
    med = lmse(seq.albedo, estimate_reflectance(seq.images, method="median").reflectance)
    mx = lmse(seq.albedo, estimate_reflectance(seq.images, method="max").reflectance)
    # Sanity: the baselines really are wrong (shadows under the eave, the tree, noise).
    assert min(med, mx) > 5e-3
    assert weiss < 0.05 * min(med, mx), (weiss, med, mx)


def test_ldr_quantised_with_clipped_highlights():
    seq = synthetic_wall(96, 128, n_images=26, seed=6, noise=0.01, quantize_bits=8, exposure=0.5)
    assert np.any(seq.images >= 1.0)  # clipped sunlit trim
    weiss = lmse(seq.albedo, estimate_reflectance(seq.images, saturation=1.0).reflectance)
    med = lmse(seq.albedo, np.median(seq.images, axis=0))
    mx = lmse(seq.albedo, seq.images.max(axis=0))
    assert weiss < 0.05 * min(med, mx), (weiss, med, mx)
    # Without excluding the clipped samples the estimate is measurably worse.
    assert lmse(seq.albedo, estimate_reflectance(seq.images).reflectance) > weiss


def test_moving_objects_and_opened_windows_are_outvoted():
    clean = synthetic_wall(96, 128, n_images=25, seed=7)
    seq = synthetic_wall(96, 128, n_images=25, seed=7, transients=6, open_windows=5)
    assert seq.transient_masks.any(axis=(1, 2)).sum() >= 8
    hit = seq.transient_masks.any(axis=0)
    r = estimate_reflectance(seq.images).reflectance
    r_clean = estimate_reflectance(clean.images).reflectance
    weiss = lmse(seq.albedo, r)
    med = lmse(seq.albedo, np.median(seq.images, axis=0))
    mx = lmse(seq.albedo, seq.images.max(axis=0))
    assert weiss < 0.05 * min(med, mx), (weiss, med, mx)
    # Where the transients were, the estimate is the one without them (to 1 % in log).
    d = np.log(r) - np.log(r_clean)
    d -= np.median(d.reshape(-1, 3), axis=0)
    assert np.abs(d[hit]).max() < 0.01


def test_zero_and_saturated_samples_do_not_poison_the_median(wall):
    base = estimate_reflectance(wall.images, saturation=50.0).reflectance
    images = wall.images.copy()
    rng = np.random.default_rng(8)
    for t in rng.choice(len(images), 6, replace=False):
        r0, c0 = rng.integers(0, 70), rng.integers(0, 100)
        images[t, r0 : r0 + 20, c0 : c0 + 25] = 0.0  # dead/black samples (log 0)
        r0, c0 = rng.integers(0, 70), rng.integers(0, 100)
        images[t, r0 : r0 + 20, c0 : c0 + 25, 1] = 50.0  # a clipped channel
    res = estimate_reflectance(images, saturation=50.0)
    assert np.all(np.isfinite(res.reflectance))
    assert _scale_free_close(res.reflectance, base, 0.02)
    assert lmse(wall.albedo, res.reflectance) < 1e-4


def test_all_black_image_in_the_stack_changes_nothing(wall):
    base = estimate_reflectance(wall.images).reflectance
    stack = np.concatenate([wall.images[:7], np.zeros_like(wall.images[:1]), wall.images[7:]])
    res = estimate_reflectance(stack)
    np.testing.assert_allclose(res.reflectance, base, rtol=1e-6)
    assert res.coverage.max() == len(wall.images)


def test_user_mask_keeps_the_rest_unchanged(wall):
    base = estimate_reflectance(wall.images, normalize="none").reflectance
    mask = np.ones(wall.images.shape[1:3], bool)
    mask[30:60, 40:80] = False  # e.g. a tree in front of the wall in every photo
    res = estimate_reflectance(wall.images, mask, normalize="none")
    assert np.all(np.isfinite(res.reflectance)) and np.all(res.reflectance > 0)
    assert np.all(res.coverage[~mask] == 0) and np.all(res.coverage[mask] == len(wall.images))
    d = np.log(res.reflectance[mask]) - np.log(base[mask])
    assert np.ptp(d - d.mean(axis=0), axis=0).max() < 0.02


def test_per_image_mask_removes_a_passer_by():
    seq = synthetic_wall(80, 112, n_images=5, seed=9, transients=2)
    clean = synthetic_wall(80, 112, n_images=5, seed=9)
    bad = lmse(seq.albedo, estimate_reflectance(seq.images).reflectance)
    good = lmse(seq.albedo, estimate_reflectance(seq.images, ~seq.transient_masks).reflectance)
    ref = lmse(clean.albedo, estimate_reflectance(clean.images).reflectance)
    assert good < bad
    assert good <= 10 * ref + 1e-6


def test_two_images():
    seq = synthetic_wall(48, 64, n_images=2, seed=10)
    res = estimate_reflectance(seq.images)
    assert np.all(np.isfinite(res.reflectance)) and np.all(res.reflectance > 0)
    for t in range(2):
        np.testing.assert_allclose(res.illumination(t) * res.reflectance, seq.images[t], rtol=2e-6)


def test_hundred_images():
    seq = synthetic_wall(40, 56, n_images=100, seed=11, noise=0.01)
    res = estimate_reflectance(seq.images)
    mx = lmse(seq.albedo, seq.images.max(axis=0))
    assert lmse(seq.albedo, res.reflectance) < 0.05 * mx


def test_constant_images_give_a_constant_reflectance():
    images = np.stack([np.full((16, 20, 3), v, np.float32) for v in (0.1, 0.5, 2.0)])
    res = estimate_reflectance(images, albedo=0.7)
    np.testing.assert_allclose(res.reflectance, 0.7, rtol=1e-5)
    np.testing.assert_allclose(res.illumination(2) * 0.7, 2.0, rtol=1e-5)


@pytest.mark.parametrize("shape", [(1, 1), (1, 40), (40, 1), (2, 1)])
def test_one_pixel_wide_inputs(shape):
    rng = np.random.default_rng(12)
    albedo = rng.uniform(0.1, 0.9, (*shape, 3)).astype(np.float32)
    light = rng.uniform(0.5, 2.0, (6, 1, 1, 3)).astype(np.float32)
    res = estimate_reflectance(albedo[None] * light, normalize="white", albedo=0.8, percentile=100)
    assert res.reflectance.shape == (*shape, 3)
    assert np.all(np.isfinite(res.reflectance))
    # A global light change per image cancels: R equals the albedo up to a per-channel scale.
    assert _scale_free_close(res.reflectance, albedo, 1e-4)


def test_grayscale_and_list_inputs(wall):
    gray = [im.mean(axis=2) for im in wall.images]
    res = estimate_reflectance(gray)
    assert res.reflectance.shape == (*wall.albedo.shape[:2], 1)
    assert lmse(wall.albedo.mean(axis=2), res.reflectance[..., 0]) < 1e-3


def test_normalisation_rules(wall):
    r = {k: estimate_reflectance(wall.images, normalize=k, albedo=0.6, percentile=95) for k in NORMALIZATIONS}
    lum = r["percentile"].reflectance @ np.asarray(LUMINANCE_WEIGHTS, np.float32)
    assert np.isclose(np.percentile(lum, 95), 0.6, rtol=1e-4)
    for ch in range(3):
        assert np.isclose(np.percentile(r["white"].reflectance[..., ch], 95), 0.6, rtol=1e-4)
        assert abs(np.log(r["none"].reflectance[..., ch]).mean()) < 1e-4
        logl = np.mean([np.log(r["input"].illumination(t)[..., ch]).mean() for t in range(len(wall.images))])
        assert abs(logl) < 1e-4
    # All rules are the same image up to per-channel scale.
    for k in NORMALIZATIONS:
        assert _scale_free_close(r[k].reflectance, r["none"].reflectance, 1e-4)
    with pytest.raises(InputError):
        estimate_reflectance(wall.images, normalize="bogus")
    with pytest.raises(InputError):
        estimate_reflectance(wall.images, albedo=-1)


def test_threads_do_not_change_the_result(wall):
    a = estimate_reflectance(wall.images, workers=1).reflectance
    b = estimate_reflectance(wall.images, workers=3).reflectance
    np.testing.assert_array_equal(a, b)


def test_errors():
    good = np.ones((3, 8, 8, 3), np.float32)
    with pytest.raises(InputError, match="at least 2"):
        estimate_reflectance(good[:1])
    with pytest.raises(ShapeMismatchError):
        estimate_reflectance([good[0], good[1, :7]])
    with pytest.raises(ShapeMismatchError):
        estimate_reflectance(good, np.ones((7, 8), bool))
    bad = good.copy()
    bad[1, 2, 3, 0] = np.nan
    with pytest.raises(InputError, match="image 1"):
        estimate_reflectance(bad)
    with pytest.raises(InputError, match=r"image 2 must hold real numbers \(float or integer\), not bool"):
        estimate_reflectance([good[0], good[1], good[2] > 0])
    with pytest.raises(InputError, match="no usable pixel"):
        estimate_reflectance(np.zeros((3, 8, 8, 3), np.float32))
    with pytest.raises(InputError):
        estimate_reflectance(good, method="retinex")
    with pytest.raises(InputError, match="ambiguous"):
        estimate_reflectance(good[0])  # one RGB image, not a stack
    red = good.copy()
    red[..., 1] = 0.0
    with pytest.raises(InputError, match="channel 1"):
        estimate_reflectance(red)


def test_progress_and_cancel(wall):
    seen = []
    estimate_reflectance(wall.images, progress=lambda f, m: seen.append(f))
    assert seen[-1] == 1.0 and seen == sorted(seen)

    def cancel(f, m):
        if f > 0.1:
            raise CancelledError("cancelled")

    with pytest.raises(CancelledError):
        estimate_reflectance(wall.images, progress=cancel, workers=2)


def test_invariants_exposure_per_image_and_fixed_pattern(wall):
    base = estimate_reflectance(wall.images, normalize="none").reflectance
    # Each photo at its own exposure, spanning 10^-4 .. 10^5 (HDR range): R is unchanged.
    scales = np.logspace(-4, 5, len(wall.images)).astype(np.float32)[:, None, None, None]
    res = estimate_reflectance(wall.images * scales, normalize="none").reflectance
    assert _scale_free_close(res, base, 1e-4)
    # A pattern fixed over time (e.g. vignetting, or paint) belongs to R: R scales by it exactly.
    y, x = np.mgrid[0:96, 0:128]
    pattern = (0.5 + 0.4 * np.cos(x / 17.0) * np.sin(y / 11.0)).astype(np.float32)[..., None]
    res = estimate_reflectance(wall.images * pattern[None], normalize="none").reflectance
    assert _scale_free_close(res, base * pattern, 1e-4)
