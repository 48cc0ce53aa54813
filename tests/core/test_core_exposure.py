"""Auto exposure (Reinhard's key value) on known HDR frames (the app-state logic around it:
tests/gui/test_gui_auto_exposure.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.exposure import KEY_VALUE, key_value_exposure, log_average_luminance


def grey(value, shape=(40, 50)):
    return np.full((*shape, 3), value, np.float32)


def test_uniform_frame_maps_to_the_key():
    for lum in (1e-4, 0.72, 3.0, 5e4):
        found = key_value_exposure(grey(lum))
        assert found.exposure == pytest.approx(math.log2(KEY_VALUE / lum), abs=1e-6)  # float32 input
        assert found.log_average == pytest.approx(lum, rel=1e-6)


def test_log_average_is_the_geometric_mean_of_luminance():
    # left half luminance a, right half b (coloured, Rec. 709 weights): mean of the logs
    frame = np.zeros((20, 40, 3), np.float32)
    frame[:, :20] = (0.5, 0.0, 0.0)  # L = 0.2126 * 0.5
    frame[:, 20:] = (0.0, 8.0, 0.0)  # L = 0.7152 * 8
    a, b = 0.2126 * 0.5, 0.7152 * 8.0
    found = key_value_exposure(frame, ignore_brightest=0.0)
    assert found.log_average == pytest.approx(math.sqrt(a * b), rel=1e-5)
    assert found.exposure == pytest.approx(math.log2(0.18 / math.sqrt(a * b)), abs=1e-5)
    assert found.pixels == 800


def test_a_sun_in_the_brightest_percent_does_not_move_the_exposure():
    rng = np.random.default_rng(1)
    frame = (rng.uniform(0.5, 2.0, (100, 100, 1)) * np.ones(3)).astype(np.float32)
    plain = key_value_exposure(frame).exposure
    frame[:7, :10] = 1e5  # a sun disc: 0.7 % of the pixels, 10^5 brighter
    with_sun = key_value_exposure(frame).exposure
    assert with_sun == pytest.approx(plain, abs=0.02)
    # counted in (no pixels left out) it darkens the picture (the log-average damps it already)
    assert key_value_exposure(frame, ignore_brightest=0.0).exposure < plain - 0.1


def test_black_pixels_are_left_out_and_a_black_frame_has_no_exposure():
    frame = grey(2.0)
    frame[:, :25] = 0.0  # a black background colour
    frame[0, 0] = np.nan
    assert key_value_exposure(frame).exposure == pytest.approx(math.log2(0.18 / 2.0), abs=1e-6)
    assert key_value_exposure(grey(0.0)) is None
    assert log_average_luminance(grey(0.0)) is None


def test_mask_and_subsampling():
    frame = grey(1.0)
    frame[:, 25:] = 16.0
    mask = np.zeros(frame.shape[:2], bool)
    mask[:, 25:] = True
    assert key_value_exposure(frame, mask=mask).log_average == pytest.approx(16.0)
    # a smooth 1000 x 1000 frame read on a coarse grid gives nearly the full answer
    y, x = np.mgrid[0:1000, 0:1000] / 1000.0
    big = (np.exp(4 * x + y)[..., None] * np.ones(3)).astype(np.float32)
    full = key_value_exposure(big, max_samples=10**7)
    coarse = key_value_exposure(big, max_samples=4096)
    assert coarse.pixels < 5000 < full.pixels
    assert coarse.exposure == pytest.approx(full.exposure, abs=0.05)


def test_bad_inputs_raise_input_error():
    with pytest.raises(InputError, match="shape"):
        key_value_exposure(np.zeros((2, 3, 4, 5)))
    with pytest.raises(InputError, match="key"):
        key_value_exposure(grey(1.0), key=0.0)
    with pytest.raises(InputError, match="ignore_brightest"):
        key_value_exposure(grey(1.0), ignore_brightest=1.0)
    with pytest.raises(InputError, match="mask"):
        key_value_exposure(grey(1.0), mask=np.ones((3, 3), bool))
