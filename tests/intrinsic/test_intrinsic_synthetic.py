"""The synthetic wall generator: ground truth consistency, moving shadows, options."""

import numpy as np

from relightviewer.intrinsic.synthetic import day_illumination, siding_albedo, sun_path, synthetic_wall


def test_images_are_albedo_times_illumination():
    seq = synthetic_wall(64, 96, n_images=10, seed=1)
    assert seq.images.shape == (10, 64, 96, 3) and seq.images.dtype == np.float32
    np.testing.assert_allclose(seq.images, seq.albedo[None] * seq.illumination, rtol=1e-6)
    assert not seq.transient_masks.any()
    assert 0.0 < seq.albedo.min() and seq.albedo.max() < 1.0


def test_shadows_move_and_light_changes_globally():
    illum = day_illumination(64, 96, 12, seed=2)
    lum = illum.mean(axis=3)
    shadowed = lum < 0.5 * lum.max(axis=0, keepdims=True)
    assert shadowed.any(axis=0).mean() > 0.3  # a large part of the wall is shadowed at some time
    assert shadowed.mean(axis=0).max() < 1.0  # and no pixel is shadowed all day
    changed = [np.mean(a != b) for a, b in zip(shadowed[:-1], shadowed[1:])]
    assert np.mean(changed) > 0.02  # the shadows move between consecutive photos
    means = lum.mean(axis=(1, 2))
    assert means.max() / means.min() > 1.5


def test_reproducible_and_seeded():
    a = synthetic_wall(32, 48, n_images=4, seed=3, noise=0.01)
    b = synthetic_wall(32, 48, n_images=4, seed=3, noise=0.01)
    c = synthetic_wall(32, 48, n_images=4, seed=4, noise=0.01)
    np.testing.assert_array_equal(a.images, b.images)
    assert not np.array_equal(a.images, c.images)


def test_transients_quantisation_and_sun_path():
    seq = synthetic_wall(64, 96, n_images=8, seed=5, transients=3, open_windows=2, quantize_bits=8)
    assert seq.transient_masks.any(axis=(1, 2)).sum() >= 3
    assert seq.images.min() >= 0.0 and seq.images.max() <= 1.0
    np.testing.assert_allclose(seq.images * 255, np.round(seq.images * 255), atol=1e-3)
    s = sun_path(9)
    np.testing.assert_allclose(np.linalg.norm(s, axis=1), 1.0)
    assert np.all(s[:, 2] > 0) and s[0, 0] < 0 < s[-1, 0]
    alb, boxes = siding_albedo(64, 96, return_windows=True)
    assert len(boxes) == 8 and alb.shape == (64, 96, 3)
