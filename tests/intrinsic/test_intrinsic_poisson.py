"""DCT Poisson integration: exact on integrable fields, equal to sparse least squares, no wrap-around."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from relightviewer.errors import InputError
from relightviewer.intrinsic.poisson import apply_laplacian, divergence, integrate_gradients, solve_neumann_poisson


def _ops(h, w):
    def d(n):
        return sp.diags([-np.ones(n - 1), np.ones(n - 1)], [0, 1], shape=(n - 1, n))

    return sp.kron(sp.eye(h), d(w)).tocsr(), sp.kron(d(h), sp.eye(w)).tocsr()


def _lsq(gx, gy, wx=None, wy=None):
    h, w = gx.shape[0], gy.shape[1]
    dx, dy = _ops(h, w)
    a = sp.vstack([dx, dy]).tocsr()
    b = np.concatenate([gx.ravel(), gy.ravel()])
    if wx is not None:
        s = sp.diags(np.sqrt(np.concatenate([wx.ravel(), wy.ravel()])))
        a, b = s @ a, s @ b
    x = spl.lsqr(a, b, atol=1e-15, btol=1e-15, iter_lim=200000)[0].reshape(h, w)
    return x - x.mean()


@pytest.mark.parametrize("shape", [(37, 53), (1, 1), (1, 9), (9, 1), (2, 2)])
def test_integrable_field_is_recovered_exactly(shape):
    rng = np.random.default_rng(0)
    r = rng.standard_normal(shape)
    r -= r.mean()
    x = integrate_gradients(np.diff(r, axis=1), np.diff(r, axis=0))
    assert x.shape == shape
    np.testing.assert_allclose(x, r, atol=1e-10)


def test_ramp_has_no_wraparound():
    # A periodic (FFT) solver would bend a ramp near the borders; the Neumann DCT solve is exact.
    y, x = np.mgrid[0:40, 0:60].astype(float)
    r = 0.3 * x - 0.7 * y
    r -= r.mean()
    out = integrate_gradients(np.diff(r, axis=1), np.diff(r, axis=0))
    np.testing.assert_allclose(out, r, atol=1e-10)


def test_noisy_field_equals_sparse_least_squares():
    rng = np.random.default_rng(1)
    gx = rng.standard_normal((23, 30))
    gy = rng.standard_normal((22, 31))
    np.testing.assert_allclose(integrate_gradients(gx, gy), _lsq(gx, gy), atol=1e-8)


def test_weighted_solve_equals_sparse_weighted_least_squares():
    rng = np.random.default_rng(2)
    gx = rng.standard_normal((20, 25))
    gy = rng.standard_normal((19, 26))
    wx = rng.uniform(0.2, 1.0, gx.shape)
    wy = rng.uniform(0.2, 1.0, gy.shape)
    wx[5:12, 4:15] = 1e-3
    wy[5:12, 4:15] = 1e-3
    out = integrate_gradients(gx, gy, wx, wy, tol=1e-12, max_iter=2000)
    np.testing.assert_allclose(out, _lsq(gx, gy, wx, wy), atol=1e-6)


def test_divergence_is_the_adjoint_of_the_differences():
    rng = np.random.default_rng(3)
    r = rng.standard_normal((11, 13))
    gx = rng.standard_normal((11, 12))
    gy = rng.standard_normal((10, 13))
    lhs = np.sum(np.diff(r, axis=1) * gx) + np.sum(np.diff(r, axis=0) * gy)
    assert np.isclose(lhs, np.sum(r * divergence(gx, gy)))
    np.testing.assert_allclose(
        apply_laplacian(solve_neumann_poisson(divergence(gx, gy))), divergence(gx, gy), atol=1e-9
    )


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match=r"gx must be \(H, W-1\) and gy \(H-1, W\)"):
        integrate_gradients(np.zeros((5, 5)), np.zeros((4, 5)))
    with pytest.raises(ValueError, match="weights_x must be non-negative"):
        integrate_gradients(np.zeros((5, 4)), np.zeros((4, 5)), -np.ones((5, 4)), np.ones((4, 5)))
    with pytest.raises(ValueError, match="weights_y must have the shape of the gradients"):
        integrate_gradients(np.zeros((5, 4)), np.zeros((4, 5)), np.ones((5, 4)), np.ones((5, 4)))
    with pytest.raises(ValueError, match="gy must be a 2-D array"):
        divergence(np.zeros((5, 4)), np.zeros(20))


def test_non_finite_gradients_are_refused_not_spread_over_the_image():
    gx, gy = np.zeros((5, 4)), np.zeros((4, 5))
    gy[1, 2] = np.nan
    with pytest.raises(InputError, match=r"gy: 1 non-finite value \(NaN or inf\)"):
        integrate_gradients(gx, gy)
    wx = np.ones((5, 4))
    wx[0, 0] = np.inf
    with pytest.raises(InputError, match="weights_x: 1 non-finite value"):
        integrate_gradients(gx, np.zeros((4, 5)), wx, None)
    with pytest.raises(InputError, match="gx must hold real numbers"):
        divergence(gx.astype(complex), np.zeros((4, 5)))


def test_integer_gradients_are_values():
    gx = np.ones((3, 4), np.int32)
    gy = np.zeros((2, 5), np.int64)
    r = integrate_gradients(gx, gy)
    np.testing.assert_allclose(np.diff(r, axis=1), 1.0, atol=1e-12)
