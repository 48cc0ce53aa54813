"""The parametric smoothness centre of the Debevec solve (issue 16 part 1): with every exposure ratio a
power of one ratio the data cannot see a ripple of that period in ln exposure, and Debevec's g'' = 0
prior puts one into an S-curve; a 4-parameter shape fitted to the same data does not."""

from __future__ import annotations

import numpy as np
import pytest
from hdr_helpers import median_rel_error
from test_hdr_scurve import _logistic_stack

from relightviewer.errors import InputError
from relightviewer.hdr import merge_exposures
from relightviewer.hdr.debevec1997 import CENTRE_OFFSETS, _schur_system, parametric_centre, solve_response_debevec
from relightviewer.hdr.response import ResponseCurve
from relightviewer.hdr.weights import hat_weights


def _lattice_samples(stack):
    ys, xs = np.mgrid[1:95:2, 1:127:2]
    return np.stack([c[ys.ravel(), xs.ravel()] for c in stack.codes], axis=1)


@pytest.fixture(scope="module")
def wide3():
    return _logistic_stack(n=3, stops=3.0)


def _pair_system(n: int, step: int = 40) -> np.ndarray:
    """``S = AᵀA`` (plus the anchor) of noise-free differences ``g(z + step) − g(z)``: the data term
    ``gᵀSg − 2(S g₀)ᵀg`` has its minimum at ``g₀``."""
    i = np.arange(n - step)
    A = np.zeros((i.size, n))
    A[i, i], A[i, i + step] = -1.0, 1.0
    S = A.T @ A
    S[n // 2, n // 2] += 1.0
    return S


def _merge_error(stack, rad, g):
    return median_rel_error(merge_exposures(stack, response=ResponseCurve(np.arange(256.0), g)).radiance, rad)


def test_periodic_ripple_is_invisible_to_the_data(wide3):
    """g and g + p(g), p periodic with the bracket's spacing (3 stops), fit the data equally well."""
    stack, _, true = wide3
    samples = _lattice_samples(stack)
    lt = np.log(stack.times)
    Z = samples[:, :, 1].astype(np.intp)
    W2 = hat_weights(256)[Z] ** 2
    S, rhs = _schur_system(Z, W2, lt, 256, 128)
    period = 3.0 * np.log(2.0)
    g = true.g[:, 1] - true.g[128, 1]
    rippled = g + 0.02 * np.sin(2 * np.pi * g / period)  # 0 at the anchor, like g

    def data_term(h):
        return h @ S @ h - 2 * rhs @ h

    bent = g + 0.02 * np.sin(2 * np.pi * g / (1.5 * period))  # not periodic with the bracket: seen
    base = data_term(g)
    assert abs(data_term(rippled) - base) < 0.02 * abs(data_term(bent) - base)


def test_parametric_centre_beats_the_zero_prior_at_wide_spacing(wide3):
    """3 × 3 EV logistic: the default curve merges within 1.1× of the true curve (1.01× here),
    Debevec's g'' = 0 centre at 1.32×; the ripple in g drops from ~0.01 to ~0.005."""
    stack, rad, true = wide3
    samples = _lattice_samples(stack)
    lt = np.log(stack.times)
    floor = median_rel_error(merge_exposures(stack, response=true).radiance, rad)
    errs, ripple = {}, {}
    for centre in ("parametric", "zero"):
        g, info = solve_response_debevec(samples, lt, monotone=True, centre=centre)
        assert info["centre"] == [centre] * 3
        assert ResponseCurve(np.arange(256.0), g).monotonicity().is_monotone
        errs[centre] = _merge_error(stack, rad, g)
        d = g - true.g
        d -= d[128]
        ripple[centre] = np.abs(d[40:216]).max()
    assert errs["parametric"] <= 1.1 * floor
    assert errs["zero"] >= 1.2 * errs["parametric"]
    assert ripple["parametric"] < 0.7 * ripple["zero"]


def test_parametric_centre_fits_its_shapes_exactly():
    """Noise-free normal equations of a logistic (offsets on the grid) and of a power law (pole at
    code 0): the centre is the curve itself (up to the anchor constant)."""
    n = 256
    y = np.arange(n) / (n - 1.0)
    c1, c2 = CENTRE_OFFSETS[6], CENTRE_OFFSETS[4]
    for g_true in (np.log(y + c1) - np.log(1 + c2 - y), 2.2 * np.log(y + 1e-3)):
        g_true = g_true - g_true[n // 2]
        S = _pair_system(n)  # a quadratic data term with its minimum at g_true
        g_c = parametric_centre(S, S @ g_true)
        assert np.max(np.abs((g_c - g_true)[1:-1])) < 1e-6


def test_parametric_centre_is_a_rising_curve():
    """Only rising candidates count: data of a falling curve leave none (the solve then uses
    g'' = 0 for that channel)."""
    n = 256
    y = np.arange(n) / (n - 1.0)
    S = _pair_system(n)
    assert parametric_centre(S, S @ -np.log(y + 0.01)) is None
    # a rising curve that flattens and dips slightly near white: the best fit would dip too
    g = np.log(y + 0.01) - 8.0 * np.maximum(y - 0.85, 0.0) ** 2
    assert np.any(np.diff(g[1:-1]) <= 0)
    g_c = parametric_centre(S, S @ g)
    assert g_c is not None and np.all(np.diff(g_c[1:-1]) > 0)


def test_reference_solver_agrees_with_a_centre(wide3):
    stack, _, _ = wide3
    samples = _lattice_samples(stack)[::6]
    lt = np.log(stack.times)
    g_s, _ = solve_response_debevec(samples, lt, reweight=False)
    g_r, info = solve_response_debevec(samples, lt, reweight=False, solver="spsolve")
    assert info["centre"] == ["parametric"] * 3
    assert np.max(np.abs(g_s - g_r)[1:-1]) < 1e-6


def test_spacing_rounding_does_not_switch_the_wide_bracket_fit_off(wide3):
    """Times of a 1.5-stop bracket that round to 1.4999999997 stops (or EXIF's 1.47) still get the
    reweighted, centred solve."""
    stack, _, _ = wide3
    samples = _lattice_samples(stack)[::4]
    lt = np.log(stack.times)
    for stops in (1.4999999997, 1.47):
        _, info = solve_response_debevec(samples, lt * (stops / 3.0))
        assert info["reweighted"] and info["centre"] == ["parametric"] * 3
    _, info = solve_response_debevec(samples, lt * (1.4 / 3.0))
    assert not info["reweighted"] and info["centre"] == ["zero"] * 3


def test_centre_choices():
    samples = np.random.default_rng(0).integers(1, 255, (300, 3, 3))
    lt = np.log([1.0, 4.0, 16.0])
    with pytest.raises(InputError, match="centre"):
        solve_response_debevec(samples, lt, centre="mean")
    _, info = solve_response_debevec(samples * 2, lt, n_codes=512)  # binned 16-bit: Debevec's prior
    assert info["centre"] == ["zero"] * 3
    _, info = solve_response_debevec(samples, np.log([1.0, 2.0, 4.0]))  # 1 EV: the data pin the ripple
    assert info["centre"] == ["zero"] * 3
