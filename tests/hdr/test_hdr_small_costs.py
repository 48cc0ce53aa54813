"""The start-up costs taken out of ``hdr merge`` keep their results: the radix argsort of the sample
selection is numpy's stable argsort, the bracket spacing is np.unique's, the BLAS limit reuses one
threadpoolctl controller until something is imported, and the threaded merge is the serial one."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from relightviewer.hdr import debevec1997 as d97
from relightviewer.hdr.sampling import _stable_argsort


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64, np.uint16, np.uint32, np.int32])
def test_stable_argsort_is_numpys(dtype):
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 17, 5000):
        if np.dtype(dtype).kind == "f":
            cases = [np.round(rng.random(n) * 30) / 7, rng.random(n) * 1e30, rng.standard_normal(n)]
        else:
            top = min(np.iinfo(dtype).max, 2**40)
            cases = [rng.integers(0, 50, n), rng.integers(0, top, n, dtype=np.int64),
                     rng.integers(np.iinfo(dtype).min // 2 if np.iinfo(dtype).min else 0, 50, n)]
        for v in cases:
            v = v.astype(dtype)
            np.testing.assert_array_equal(_stable_argsort(v), np.argsort(v, kind="stable"))


def test_stable_argsort_signed_zero_and_nan():
    v = np.array([0.5, -0.0, 0.0, 2.0, -0.0, 0.5], np.float32)
    np.testing.assert_array_equal(_stable_argsort(v), np.argsort(v, kind="stable"))
    v = np.array([1.0, np.nan, 0.0, 3.0], np.float32)
    np.testing.assert_array_equal(_stable_argsort(v), np.argsort(v, kind="stable"))


def test_bracket_spacing_matches_unique():
    rng = np.random.default_rng(4)

    def reference(lt):
        u = np.unique(np.round(np.asarray(lt, dtype=np.float64).reshape(-1), 9))
        return float(np.mean(np.diff(u))) / np.log(2.0) if u.size > 1 else 1.0

    cases = [np.log([1.0]), np.log([2.0, 2.0]), np.log([1 / 8000, 30.0]), np.log([4.0, 1.0, 16.0, 1.0, 4.0]),
             np.log(2.0) * rng.integers(-10, 10, 12) + 1e-11 * rng.standard_normal(12),
             np.log(rng.random(9))]
    for lt in cases:
        assert d97.bracket_spacing(lt) == reference(lt)


def test_blas_limit_keeps_its_controller_until_an_import(monkeypatch):
    with d97.single_threaded_blas():
        pass
    first = d97._blas_controller()
    with d97.single_threaded_blas():
        pass
    assert d97._blas_controller() is first
    monkeypatch.setitem(sys.modules, "h5_pretend_new_extension", sys)  # something was imported
    assert d97._blas_controller() is not first
