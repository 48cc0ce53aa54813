"""Grosse et al. (2009) LMSE: matches the reference loop, scale invariance per window, edge cases."""

import numpy as np
import pytest

from relightviewer.intrinsic.lmse import lmse


def _reference(correct, estimate, mask, window_size=20, window_shift=10):
    """The ``local_error`` of Grosse et al.'s released intrinsic.py (loops), for one channel."""

    def ssq_error(c, e, m):
        if np.sum(e**2 * m) > 1e-5:
            alpha = np.sum(c * e * m) / np.sum(e**2 * m)
        else:
            alpha = 0.0
        return np.sum(m * (c - alpha * e) ** 2)

    big_m, big_n = correct.shape[:2]
    ssq = total = 0.0
    for i in range(0, big_m - window_size + 1, window_shift):
        for j in range(0, big_n - window_size + 1, window_shift):
            sl = np.s_[i : i + window_size, j : j + window_size]
            ssq += ssq_error(correct[sl], estimate[sl], mask[sl])
            total += np.sum(mask[sl] * correct[sl] ** 2)
    return ssq / total


def test_matches_reference_loop():
    rng = np.random.default_rng(0)
    t = rng.random((63, 85))
    e = t * (1 + 0.3 * rng.standard_normal(t.shape))
    m = rng.random(t.shape) > 0.2
    assert np.isclose(lmse(t, e, m), _reference(t, e, m.astype(float)), rtol=1e-10)
    assert np.isclose(lmse(t, e), _reference(t, e, np.ones_like(t)), rtol=1e-10)


def test_scale_invariance_and_bounds():
    rng = np.random.default_rng(1)
    t = rng.random((50, 50, 3))
    assert lmse(t, 7.5 * t) < 1e-12
    assert np.isclose(lmse(t, np.zeros_like(t)), 1.0)
    # A per-channel scale is free too.
    assert lmse(t, t * np.array([0.5, 2.0, 9.0])) < 1e-12
    # Scales that change only between windows that never share pixels are free as well.
    e = t[..., 0].copy()
    e[:, 25:] *= 3.0
    assert lmse(t[..., 0], e, window=25, step=25) < 1e-12
    assert lmse(t[..., 0], e) > 1e-3  # ... but not for overlapping windows across the seam


def test_small_images_use_one_clipped_window():
    t = np.linspace(0.1, 1.0, 7).reshape(1, 7)
    assert lmse(t, 2 * t) < 1e-12
    assert lmse(t, t[:, ::-1]) > 0.01


def test_errors():
    with pytest.raises(ValueError):
        lmse(np.ones((4, 4)), np.ones((4, 5)))
    with pytest.raises(ValueError):
        lmse(np.zeros((4, 4)), np.ones((4, 4)))
