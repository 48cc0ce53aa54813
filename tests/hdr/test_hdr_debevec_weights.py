"""The damped noise-variance iteration for wide brackets (issue 16 part 1): undamped, the leave-one-out
update alternates; for brackets spaced >= 1.5 stops it is damped and run to its fixed point."""

from __future__ import annotations

import numpy as np
import pytest
from hdr_helpers import median_rel_error
from test_hdr_scurve import _logistic_stack

from relightviewer.errors import InputError
from relightviewer.hdr import merge_exposures
from relightviewer.hdr.weights import noise_weights


def _grid_samples(stack):
    ys, xs = np.mgrid[0:96:2, 0:128:2]
    return np.stack([c[ys.ravel(), xs.ravel()] for c in stack.codes], axis=1)


@pytest.fixture(scope="module")
def wide5():
    stack, rad, true = _logistic_stack(n=5, stops=2.0)
    return stack, rad, true, _grid_samples(stack)


def test_damped_estimate_settles_and_merges_better(wide5):
    """5 × 2 EV logistic, true curve: the default (6 iterations damped by ½) merges ~7 % better than
    3 undamped ones, and its last step changes the weights far less than an undamped step does."""
    stack, rad, true, samples = wide5
    lt = np.log(stack.times)

    def weights(**kw):
        return noise_weights(samples, true.g, lt, **kw)

    def error(w):
        return median_rel_error(merge_exposures(stack, response=true, weights=w).radiance, rad)

    w_default = weights()
    assert np.array_equal(w_default, weights(iterations=6, damping=0.5))
    assert error(w_default) < 0.95 * error(weights(iterations=3, damping=0.0))
    mid = slice(20, 236)

    def step(a, b):
        return np.abs(np.log(a[mid] / b[mid])).max()

    damped = step(weights(iterations=5, damping=0.5), w_default)
    undamped = step(weights(iterations=3, damping=0.0), weights(iterations=4, damping=0.0))
    assert damped < 0.5 * undamped


def test_one_stop_brackets_keep_three_undamped_iterations():
    rng = np.random.default_rng(3)
    samples = rng.integers(0, 256, (500, 4, 3))
    g = np.repeat(np.log(np.linspace(1e-3, 1.0, 256))[:, None], 3, axis=1)
    lt = np.log([1.0, 2.0, 4.0, 8.0])
    assert np.array_equal(noise_weights(samples, g, lt), noise_weights(samples, g, lt, iterations=3, damping=0.0))
    with pytest.raises(InputError, match="damping"):
        noise_weights(samples, g, lt, damping=1.0)
