"""The block fit of coarse patch grids (relightviewer.diffuse.sources._smooth_blocks): the fast
path of auto's 64-row reference equals the pixel-by-pixel block sums it replaced."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse.exact import exact_irradiance
from relightviewer.diffuse.sources import pixel_source, scan_source
from relightviewer.probe.convert import convert_probe
from relightviewer.probe.layouts import latlong_directions

# Stated tolerances of the fit against the pixel-by-pixel block sums: power, moments and SH
# coefficients relative to their largest value, the grids' exact irradiance relative to its
# mean.  The fit is exact for a constant radiance and quadratic weights; its error is the
# weights' third derivatives times the radiance's variation, so it grows as the cube of a
# block's angular size.  These tiny probes have blocks of 2–3 pixels of 1–3° with a sun 3000×
# the sky in some (measured: sums 3e-9 – 4.7e-6, irradiance 1.2e-6 – 1.2e-5); at the sizes
# where auto's 64-row reference uses blocks (≥ 900² disks, ≥ 500² faces: blocks ≤ 0.4°) sums
# ≤ 1.1e-8, irradiance ≤ 4.1e-8 (test_block_fit_at_a_real_size: 1024² angular, 512² faces; a
# 4096² mirror ball with a 0.27° sun: 4.3e-7).  Against the full-resolution exact irradiance
# auto's reference itself errs by 1e-3 – 5e-3 (benchmarks/diffuse.md).
SUMS_TOL = 2e-5
IRRADIANCE_TOL = 5e-5
REAL_SUMS_TOL = 1e-7
REAL_IRRADIANCE_TOL = 5e-7


def _sunny(layout: str, size: int) -> np.ndarray:
    ll = np.full((64, 128, 3), 0.4, np.float32)
    ll[..., 1] *= 1.3
    ll[..., 2] = np.linspace(0.1, 0.9, 128)[None, :]  # a gradient: the radiance varies in a block
    ll[18:20, 40:42] = 3e3  # a small sun
    return convert_probe(ll, "latlong", layout, size=size)


@pytest.mark.parametrize("layout,size,height", [("angular", 256, 8), ("mirrorball", 256, 8), ("cube", 70, 8),
                                                ("cross-h", 64, 8)])
def test_block_fit_equals_the_pixel_block_sums(layout, size, height):
    """Blocks of 2–3 pixels (partial ones at the quadrant's edge, one pixel wide on the 70² cube),
    the rim zone's blocks summed from their pixels: power, moments and SH bands 0–2 as the exact
    block sums."""
    _compare(pixel_source(_sunny(layout, size), layout), height, SUMS_TOL, IRRADIANCE_TOL)


@pytest.mark.slow
@pytest.mark.parametrize("layout,size", [("angular", 1024), ("cube", 512)])
def test_block_fit_at_a_real_size(layout, size):
    """A 1024² angular map (3 × 3 blocks of 0.5°) and 512² faces (4 × 4 of 0.45°) into 32 rows;
    their SH projection alone in blocks of 4 and 2 pixels."""
    _compare(pixel_source(_sunny(layout, size), layout), 32, REAL_SUMS_TOL, REAL_IRRADIANCE_TOL)


def _compare(src, height, tol, e_tol):
    sh_fit, fit = scan_source(src, 2, height)
    _, pixels = scan_source(src, None, height, fit=False)
    sh_pixels = scan_source(src, 2, None, fit=False)[0]  # SH from every pixel (no blocks)
    sh_only = scan_source(src, 2, None)[0]  # blocks of size // 256 pixels (max 8) from 512² on
    assert np.abs(sh_only - sh_pixels).max() <= tol * np.abs(sh_pixels).max()
    assert fit.power.shape == pixels.power.shape
    assert np.abs(fit.power - pixels.power).max() <= tol * np.abs(pixels.power).max()
    assert np.abs(fit.moment - pixels.moment).max() <= tol * np.abs(pixels.moment).max()
    assert np.abs(sh_fit - sh_pixels).max() <= tol * np.abs(sh_pixels).max()
    dirs = latlong_directions(8)
    e_fit = exact_irradiance(None, dirs, patches=fit)
    e_pix = exact_irradiance(None, dirs, patches=pixels)
    assert np.abs(e_fit - e_pix).max() <= e_tol * e_pix.mean()


def test_block_fit_keeps_the_white_furnace():
    """Radiance 1 everywhere (a disk's corners weigh nothing): the fitted blocks' powers sum to
    4π (the fit of the weights is exact for a constant radiance to third order) and their first
    moments to those of the pixel-by-pixel sums (a disk's are not quite 0 along z: its rim
    pixels' quadrature)."""
    for layout, size in (("angular", 200), ("mirrorball", 200), ("cube", 48)):
        img = np.ones((6, size, size, 3) if layout == "cube" else (size, size, 3), np.float32)
        src = pixel_source(img, layout)
        fit, pixels = scan_source(src, None, 4)[1], scan_source(src, None, 4, fit=False)[1]
        # (blocks of 3 × 3 pixels of ~2° here: 1.9e-7 measured on the cube)
        np.testing.assert_allclose(fit.power.sum(axis=0), 4 * np.pi, rtol=1e-6)
        np.testing.assert_allclose(fit.moment.sum(axis=0), pixels.moment.sum(axis=0), rtol=0, atol=1e-6)


def test_odd_sizes_and_fine_grids_keep_the_pixel_sums():
    """An odd-sized disk (a shared centre row and column) and one-pixel bins are summed pixel by
    pixel, as before: fit=True and fit=False agree to the last bit."""
    src = pixel_source(_sunny("angular", 255), "angular")
    a, b = scan_source(src, 2, 8), scan_source(src, 2, 8, fit=False)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1].power, b[1].power)


def test_mirror_ball_pixel_moments_in_closed_form():
    """The closed-form first moment of mirror-ball pixels wholly inside the disk equals a
    32 × 32-point quadrature of them (and the 8 × 8 one it replaced in the rim zone) to 1e-8 of
    the pixel's solid angle, up to the rim (measured: 5.5e-9 and 6.4e-9; 128 × 128 points
    agree with 32 × 32)."""
    from relightviewer.diffuse.sources import _ball_pixel_moment, _disk_moment, _leggauss01

    h = 2.0 / 4096
    rng = np.random.default_rng(0)
    r, t = 1.0 - 0.03 * rng.random(300), 0.5 * np.pi * rng.random(300)
    a, b = r * np.cos(t), r * np.sin(t)
    inside = np.hypot(a + 0.5 * h, b + 0.5 * h) <= 1.0
    a, b = a[inside], b[inside]
    closed = _ball_pixel_moment(a, b, h)
    for n in (8, 32):
        g, w = _leggauss01(n)
        weight = 4.0 * np.broadcast_to((w[:, None] * w[None, :]).ravel(), (a.size, n * n))
        sa = a[:, None] + h * np.repeat(g, n)[None, :]
        sb = b[:, None] + h * np.tile(g, n)[None, :]
        quad = _disk_moment("mirrorball", sa, sb, weight) * h * h
        assert np.abs(quad - closed).max() <= 1e-8 * 4.0 * h * h
