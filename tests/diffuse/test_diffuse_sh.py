"""Spherical-harmonic irradiance: basis, projection, convolution, windows, JSON/GLSL coefficients."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.diffuse import irradiance_map
from relightviewer.diffuse.sh import (
    SH9_BASIS_CONSTANTS,
    clamped_cosine_coeffs,
    read_sh_json,
    sh_basis,
    sh_evaluate,
    sh_irradiance_coeffs,
    sh_irradiance_map,
    sh_min_value,
    sh_project,
    sh_window,
    write_sh_json,
)
from relightviewer.errors import FormatError, InputError
from relightviewer.probe.layouts import cube_directions, cube_solid_angles, latlong_directions, latlong_solid_angles


def _random_dirs(n, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def test_order2_basis_is_the_documented_polynomials():
    d = _random_dirs(200)
    x, y, z = d.T
    expected = np.stack(
        [np.ones_like(x), y, z, x, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], axis=-1
    ) * SH9_BASIS_CONSTANTS
    np.testing.assert_allclose(sh_basis(d, 2), expected, atol=1e-14)
    np.testing.assert_allclose(SH9_BASIS_CONSTANTS[[0, 1, 4, 6, 8]], [0.282095, 0.488603, 1.092548, 0.315392, 0.546274],
                               atol=1e-6)


def test_basis_is_orthonormal_up_to_order_4():
    h = 256
    b = sh_basis(latlong_directions(h), 4)
    gram = np.einsum("hwk,hwj,hw->kj", b, b, latlong_solid_angles(h))
    np.testing.assert_allclose(gram, np.eye(25), atol=1e-4)


def test_addition_theorem_holds_for_every_band():
    # Σ_m Y_lm(a) Y_lm(b) = (2l+1)/(4π) P_l(a·b): pins the normalisation of the recurrence.
    a, b = _random_dirs(50, 1), _random_dirs(50, 2)
    ya, yb = sh_basis(a, 6), sh_basis(b, 6)
    t = np.sum(a * b, axis=-1)
    for ll in range(7):
        sl = slice(ll * ll, (ll + 1) ** 2)
        lhs = np.sum(ya[:, sl] * yb[:, sl], axis=-1)
        rhs = (2 * ll + 1) / (4 * np.pi) * np.polynomial.legendre.legval(t, [0] * ll + [1])
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_clamped_cosine_coefficients():
    a = clamped_cosine_coeffs(6)
    np.testing.assert_allclose(a, [np.pi, 2 * np.pi / 3, np.pi / 4, 0, -np.pi / 24, 0, np.pi / 64], atol=1e-15)


@pytest.mark.parametrize("shape", [(1, 2), (2, 4), (3, 6), (16, 32), (64, 128)])
def test_constant_probe_projects_exactly(shape):
    c = sh_project(np.full(shape + (3,), 2.5, np.float32), 4)
    np.testing.assert_allclose(c[0], 2.5 * 2 * np.sqrt(np.pi), rtol=1e-13)
    assert np.abs(c[1:]).max() < 1e-11 * c[0, 0]


@pytest.mark.parametrize("layout,size", [("latlong", 1), ("latlong", 16), ("cube", 1), ("cube", 8)])
@pytest.mark.parametrize("probe_shape", [(1, 2), (32, 64)])
def test_white_furnace_sh(layout, size, probe_shape):
    e = irradiance_map(np.ones(probe_shape + (3,), np.float32), "sh", layout=layout, size=size)
    assert e.dtype == np.float32
    assert e.shape == ((size, 2 * size, 3) if layout == "latlong" else (6, size, size, 3))
    np.testing.assert_allclose(e, np.pi, rtol=1e-6)


def test_projection_matches_pixel_centre_quadrature_on_fine_maps():
    probe = np.random.default_rng(3).random((128, 256, 3)).astype(np.float32)
    c = sh_project(probe, 3)
    d = latlong_directions(128)
    midpoint = np.einsum("hwk,hwc,hw->kc", sh_basis(d, 3), probe.astype(np.float64), latlong_solid_angles(128))
    np.testing.assert_allclose(c, midpoint, atol=2e-4 * np.abs(c).max())


def test_single_pixel_irradiance_is_the_truncated_kernel():
    # A single bright pixel of power P at s: E_SH(n) = P Σ_l Â_l (2l+1)/4π P_l(n·s) (up to the pixel's size).
    h = 256
    probe = np.zeros((h, 2 * h, 3), np.float32)
    probe[70, 300] = 1000.0
    s = latlong_directions(h)[70, 300]
    power = 1000.0 * latlong_solid_angles(h)[70, 300]
    n = _random_dirs(100, 4)
    e = sh_evaluate(sh_irradiance_coeffs(sh_project(probe, 4)), n)[:, 0]
    t = n @ s
    a = clamped_cosine_coeffs(4)
    expected = power * sum(a[ll] * (2 * ll + 1) / (4 * np.pi) * np.polynomial.legendre.legval(t, [0] * ll + [1])
                           for ll in range(5))
    np.testing.assert_allclose(e, expected, rtol=1e-3, atol=1e-4 * power)


def test_cosine_lobe_closed_form_sh_converges():
    # L(ω) = max(0, a·ω): E(n) = (2/3)((π−γ) cos γ + sin γ) with γ the angle between n and a.
    h = 256
    a = np.array([0.3, 0.8, -0.52])
    a /= np.linalg.norm(a)
    probe = np.maximum(latlong_directions(h) @ a, 0.0)[..., None].repeat(3, axis=-1).astype(np.float32)
    n = _random_dirs(300, 5)
    gamma = np.arccos(np.clip(n @ a, -1, 1))
    closed = 2.0 / 3.0 * ((np.pi - gamma) * np.cos(gamma) + np.sin(gamma))
    errors = []
    for order in (2, 4, 8):
        e = sh_evaluate(sh_irradiance_coeffs(sh_project(probe, order)), n)[:, 1]
        errors.append(np.abs(e - closed).max() / closed.mean())
    # The lobe's irradiance has bands weighted by Â_l², so truncation error falls fast with order.
    assert errors[0] < 0.03 and errors[1] < 6e-3 and errors[2] < 1.5e-3
    assert errors[0] > errors[1] > errors[2]


def test_windows():
    np.testing.assert_allclose(sh_window(2, "hann"), [1.0, 0.75, 0.25])
    np.testing.assert_allclose(sh_window(2, "lanczos"), [1.0, np.sinc(1 / 3), np.sinc(2 / 3)])
    np.testing.assert_array_equal(sh_window(2, None), [1.0, 1.0, 1.0])
    with pytest.raises(InputError):
        sh_window(2, "gauss")


def _sun_probe(h=64):
    probe = np.full((h, 2 * h, 3), 0.2, np.float32)
    probe[h // 4, h // 2] = 5e5
    return probe


def test_sun_rings_negative_and_dering_removes_it():
    coeffs = sh_project(_sun_probe(), 2)
    plain = sh_irradiance_coeffs(coeffs)
    assert sh_min_value(plain).min() < 0  # the truncated series of a sun rings below zero
    dering = sh_irradiance_coeffs(coeffs, "dering")
    assert sh_min_value(dering).min() >= -1e-9 * plain[0].max()
    # the deringing window keeps the DC term (power) and is weaker than full Hann where possible
    np.testing.assert_allclose(dering[0], plain[0])
    # maps are clamped at zero in every case
    for window in (None, "hann", "lanczos", "dering"):
        m = sh_irradiance_map(sh_irradiance_coeffs(coeffs, window), "latlong", 32)
        assert m.min() >= 0 and np.all(np.isfinite(m))
    # nothing to dering on a smooth probe: the window is all ones
    smooth = sh_project(np.ones((8, 16, 3), np.float32) + latlong_directions(8)[..., 1:2] * 0.5, 2)
    np.testing.assert_allclose(sh_irradiance_coeffs(smooth, "dering"), sh_irradiance_coeffs(smooth))


def test_json_round_trip_and_glsl_coefficients(tmp_path):
    probe = np.random.default_rng(6).random((16, 32, 3)).astype(np.float32) * 3
    coeffs = sh_project(probe, 2)
    doc = write_sh_json(tmp_path / "c.json", coeffs, "hann", source={"input": "x.hdr"})
    back = read_sh_json(tmp_path / "c.json")
    assert back["order"] == 2 and back["count"] == 9 and back["window"] == "hann"
    np.testing.assert_allclose(back["irradiance"], sh_irradiance_coeffs(coeffs, "hann"))
    np.testing.assert_allclose(back["radiance"], coeffs)
    assert "sh9Irradiance" in doc["glsl_source"]
    # the GLSL polynomial with the premultiplied "glsl" coefficients reproduces E exactly
    g = back["glsl"]
    n = _random_dirs(64, 7)
    x, y, z = n.T
    poly = np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], axis=-1)
    np.testing.assert_allclose(np.maximum(poly @ g, 0), np.maximum(sh_evaluate(back["irradiance"], n), 0), atol=1e-12)


def test_json_errors(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_sh_json(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(FormatError, match="bad.json"):
        read_sh_json(tmp_path / "bad.json")
    (tmp_path / "other.json").write_text('{"format": "something else"}')
    with pytest.raises(FormatError, match="not a relightviewer SH"):
        read_sh_json(tmp_path / "other.json")


def test_bad_arguments():
    with pytest.raises(InputError):
        sh_project(np.ones((4, 8)), 2)
    with pytest.raises(InputError):
        sh_project(np.ones((4, 8, 3)), -1)
    with pytest.raises(InputError):
        sh_irradiance_coeffs(np.ones((8, 3)))
    with pytest.raises(InputError):
        sh_irradiance_map(np.ones((9, 3)), "angular", 8)


def test_non_finite_inputs_are_refused_not_projected():
    probe = np.ones((8, 16, 3), np.float32)
    probe[2, 3, 1] = np.nan
    with pytest.raises(InputError, match=r"probe: 1 non-finite value \(NaN or inf\)"):
        sh_project(probe, 2)
    coeffs = np.ones((9, 3))
    coeffs[4, 0] = np.inf
    for call in (lambda: sh_irradiance_coeffs(coeffs), lambda: sh_evaluate(coeffs, np.array([[0.0, 1.0, 0.0]])),
                 lambda: sh_irradiance_map(coeffs, "latlong", 4)):
        with pytest.raises(InputError, match="coefficients: 1 non-finite value"):
            call()
    # the caller that checked the probe already can skip the scan; the result is the same
    clean = np.ones((8, 16, 3), np.float32)
    np.testing.assert_array_equal(sh_project(clean, 2, finite="allow"), sh_project(clean, 2))


def test_integer_probes_project_as_values():
    codes = np.full((8, 16, 3), 7, np.uint8)
    np.testing.assert_allclose(sh_project(codes, 2), sh_project(np.full((8, 16, 3), 7.0), 2), rtol=1e-12)


def test_cube_and_latlong_outputs_agree():
    coeffs = sh_irradiance_coeffs(sh_project(np.random.default_rng(8).random((16, 32, 3)), 2))
    cube = sh_irradiance_map(coeffs, "cube", 4)
    np.testing.assert_allclose(cube, np.maximum(sh_evaluate(coeffs, cube_directions(4)), 0), rtol=1e-6)
    ll = sh_irradiance_map(coeffs, "latlong", 8)
    np.testing.assert_allclose(ll, np.maximum(sh_evaluate(coeffs, latlong_directions(8)), 0), rtol=1e-6)
    # both maps hold the same irradiance: their solid-angle means agree (each within its own
    # quadrature error of the exact mean, c_00 · Y_00, the clamp at 0 being inactive here)
    assert float(ll.min()) > 0.0 and float(cube.min()) > 0.0
    exact = coeffs[0] * 0.5 / math.sqrt(math.pi)
    mean_ll = (ll * latlong_solid_angles(8)[..., None]).sum(axis=(0, 1)) / (4 * math.pi)
    mean_cube = (cube * cube_solid_angles(4)[..., None]).sum(axis=(0, 1, 2)) / (4 * math.pi)
    np.testing.assert_allclose(mean_ll, exact, rtol=1e-3)  # measured 1e-4
    np.testing.assert_allclose(mean_cube, exact, rtol=1e-3)  # measured 1e-8
