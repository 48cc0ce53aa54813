"""Irradiance straight from angular maps, mirror balls and cube maps (relightviewer.diffuse.sources)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.diffuse import compute_irradiance, probe_sh_project
from relightviewer.diffuse.sh import sh_basis, sh_project
from relightviewer.diffuse.sources import (
    PixelSource,
    cube_face_solid_angles,
    disk_row_solid_angles,
    pixel_source,
    scan_source,
    source_sh_project,
)
from relightviewer.errors import InputError, RelightError, ShapeMismatchError
from relightviewer.probe import layouts
from relightviewer.probe.convert import convert_probe, cube_to_layout, probe_power

# A smooth, positive order-2 radiance: L(d) = Σ c_k Y_k(d).
_C = np.array([[3.0, 2.5, 2.0], [0.6, 0.5, 0.4], [-0.3, 0.2, 0.1], [0.4, -0.2, 0.3], [0.2, 0.1, -0.1],
               [-0.1, 0.15, 0.05], [0.25, 0.2, 0.3], [0.05, -0.1, 0.1], [-0.2, 0.1, 0.05]])


def _smooth(directions):
    return (sh_basis(directions, 2) @ _C).astype(np.float32)


def _disk_image(layout, n, fn):
    d, inside = layouts.disk_directions(layout, n)
    img = fn(d)
    img[~inside] = 0.0
    return img


def _cube_image(n, fn):
    return fn(layouts.cube_directions(n))


@pytest.mark.parametrize("layout", ["angular", "mirrorball"])
@pytest.mark.parametrize("n", [1, 2, 7, 64, 65])
def test_disk_solid_angles_match_layouts_and_sum_to_4pi(layout, n):
    mine = disk_row_solid_angles(layout, n)
    theirs = layouts.disk_solid_angles(layout, n, subsamples=16)
    assert mine.shape == (n, n)
    # rim pixels (a kink in the integrand) differ by quadrature error only: 1e-4 of a mean pixel
    tol = 1e-4 if n >= 64 else 3e-2
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=tol * 4 * math.pi / n**2)
    assert abs(mine.sum() - 4 * math.pi) < (1e-5 if n >= 64 else 2e-3)
    # rows in blocks are the same numbers
    np.testing.assert_allclose(disk_row_solid_angles(layout, n, 0, n // 2 + 1),
                               mine[: n // 2 + 1], rtol=0, atol=1e-15)


def test_cube_face_solid_angles_sum_to_4pi():
    for n in (1, 3, 16):
        assert abs(6 * cube_face_solid_angles(n).sum() - 4 * math.pi) < 1e-12
        np.testing.assert_allclose(cube_face_solid_angles(n), layouts.cube_solid_angles(n)[0], atol=1e-15)


@pytest.mark.parametrize("layout,n", [("angular", 9), ("angular", 16), ("mirrorball", 11), ("mirrorball", 16),
                                      ("cube", 5), ("cube", 8), ("cross-h", 6), ("strip", 3)])
def test_every_pixel_counted_once(layout, n):
    """The symmetric quadrant blocks visit every pixel once: power and first moment as a
    plain per-pixel sum."""
    rng = np.random.default_rng(3)
    if layout in ("angular", "mirrorball"):
        img = rng.random((n, n, 3)).astype(np.float32)
        om = disk_row_solid_angles(layout, n)
        power = (img.astype(np.float64) * om[..., None]).reshape(-1, 3).sum(axis=0)
    else:
        cube = rng.random((6, n, n, 3)).astype(np.float32)
        img = cube if layout == "cube" else cube_to_layout(cube, layout)
        power = probe_power(cube, "cube")
    src = pixel_source(img, layout)
    total = sum((rad * om[:, None]).sum(axis=0) for rad, _, om, _ in src.blocks(4))
    np.testing.assert_allclose(total, power, rtol=1e-12)
    # the parity-folded SH equals the plain per-sample sum
    plain = sum(sh_basis(d, 4).T @ (rad * om[:, None]) for rad, d, om, _ in src.blocks(4))
    np.testing.assert_allclose(source_sh_project(src, 4, rows=3), plain, rtol=0, atol=1e-12)


@pytest.mark.parametrize("layout", ["angular", "mirrorball", "cube"])
def test_sh_of_a_known_series(layout):
    """A radiance that *is* an order-2 series projects back onto its coefficients."""
    img = _cube_image(96, _smooth) if layout == "cube" else _disk_image(layout, 256, _smooth)
    c = probe_sh_project(img, layout, 2)
    # The ball's rim ring (r > 0.98, 4 % of the sphere) squeezes ~23° of directions into a few
    # pixels: a pixel-centre value there stands for degrees, hence the looser bound.
    tol = 6e-3 if layout == "mirrorball" else 3e-4
    np.testing.assert_allclose(c, _C, rtol=0, atol=tol * np.abs(_C).max())


@pytest.mark.parametrize("layout", ["angular", "mirrorball", "cross-h"])
def test_sh_equals_sh_of_the_latlong_conversion(layout):
    """Item 1's test: the SH from the source pixels equals the SH of the source converted to a
    lat-long (the old path), within the conversion's own error."""
    rng = np.random.default_rng(5)
    ll = np.ones((128, 256, 3), np.float32) * rng.uniform(0.5, 1.5, 3).astype(np.float32)
    d = layouts.latlong_directions(128)
    ll *= (1.0 + 0.8 * np.clip(d[..., 1:2], 0, 1) + 0.3 * d[..., 0:1]).astype(np.float32)  # sky + a side
    sun = np.exp(-((d - np.array([0.5, 0.6, -0.62]) / np.linalg.norm([0.5, 0.6, -0.62])) ** 2).sum(-1) / 0.02)
    ll += (20.0 * sun[..., None]).astype(np.float32)
    size = 128 if layout == "cross-h" else 256
    src = convert_probe(ll, "latlong", layout, size=size)
    direct = probe_sh_project(src, layout, 4)
    via_latlong = sh_project(convert_probe(src, layout, "latlong", size=256), 4)
    scale = np.abs(via_latlong).max()
    np.testing.assert_allclose(direct, via_latlong, rtol=0, atol=1.5e-3 * scale)
    np.testing.assert_allclose(direct[0], via_latlong[0], rtol=1e-3)


@pytest.mark.parametrize("layout", ["angular", "mirrorball", "cube", "strip"])
@pytest.mark.parametrize("method", ["sh", "exact", "auto"])
def test_white_furnace_every_layout(layout, method):
    n = 96
    if layout in ("angular", "mirrorball"):
        img = np.ones((n, n, 3), np.float32)
    else:
        img = np.ones((6, 32, 32, 3), np.float32)
        if layout == "strip":
            img = cube_to_layout(img, "strip")
    res = compute_irradiance(img, method, source_layout=layout, size=8)
    np.testing.assert_allclose(res.map, np.pi, rtol=1e-3)
    assert res.map.shape == (8, 16, 3)
    cube = compute_irradiance(img, method, source_layout=layout, layout="cube", size=4)
    np.testing.assert_allclose(cube.map, np.pi, rtol=1e-3)


@pytest.mark.parametrize("layout", ["angular", "mirrorball", "cross-v"])
def test_exact_with_a_sun_is_no_worse_than_the_latlong_path(layout):
    """Exact irradiance of a probe with a one-pixel sun, made into ``layout``: summed from the
    source pixels it is as close to the original's exact irradiance as the old path (convert to
    a lat-long, then sum) — closer, in fact — so the sun keeps its direction and power."""
    ll = np.full((64, 128, 3), 0.2, np.float32)
    ll[20, 40] = 2.0e4
    truth = compute_irradiance(ll, "exact", size=16).map.astype(np.float64)
    src = convert_probe(ll, "latlong", layout, size=64 if layout == "cross-v" else 160)
    direct = compute_irradiance(src, "exact", source_layout=layout, size=16).map
    old = compute_irradiance(convert_probe(src, layout, "latlong", size=128), "exact", size=16).map
    err_direct = np.abs(direct - truth) / truth.mean()
    err_old = np.abs(old - truth) / truth.mean()
    assert err_direct.max() <= err_old.max() and err_direct.mean() <= err_old.mean()
    assert err_direct.max() < 0.02 and err_direct.mean() < 5e-3
    auto = compute_irradiance(src, "auto", source_layout=layout, size=16)
    assert auto.method == "exact"
    assert (np.abs(auto.map - truth) / truth.mean()).max() < 0.03


def test_full_resolution_bins_are_converged():
    """The default full-resolution exact grid (half the equivalent height) is as accurate as
    one patch per pixel."""
    ll = np.full((64, 128, 3), 0.5, np.float32)
    ll[10:12, 70:72] = 5e3
    truth = compute_irradiance(ll, "exact", size=16).map
    src = pixel_source(convert_probe(ll, "latlong", "angular", size=192), "angular")
    from relightviewer.diffuse import _exact_from_patches

    fine = _exact_from_patches(scan_source(src, None, 128)[1], "latlong", 16, None, full=True)
    default = compute_irradiance(src.image, "exact", source_layout="angular", size=16).map
    err_fine = (np.abs(fine - truth) / truth.mean()).max()
    err_default = (np.abs(default - truth) / truth.mean()).max()
    assert err_default < 1.5 * err_fine and err_default < 0.01


def test_source_checks():
    with pytest.raises(InputError, match="pixel sources"):
        pixel_source(np.ones((8, 16, 3)), "latlong")
    bad = np.ones((8, 8, 3), np.float32)
    bad[2, 2] = np.nan
    with pytest.raises(RelightError, match="NaN"):
        compute_irradiance(bad, "sh", source_layout="angular")
    with pytest.raises(ShapeMismatchError):
        compute_irradiance(np.ones((8, 9, 3), np.float32), "sh", source_layout="angular")
    assert isinstance(pixel_source(np.ones((4, 4, 3)), "mirrorball"), PixelSource)


def test_run_diffuse_does_not_convert_the_probe(tmp_path, monkeypatch):
    """probe diffuse on an angular map reads its pixels; no lat-long conversion is made."""
    from relightviewer.imageio import write_image
    from relightviewer.probe import convert as convert_mod
    from relightviewer.tasks.diffuse import DiffuseOptions, run_diffuse

    ang = np.ones((64, 64, 3), np.float32)
    write_image(tmp_path / "sky_angular.hdr", ang)

    def refuse(*args, **kwargs):
        raise AssertionError("converted")

    monkeypatch.setattr(convert_mod, "convert_probe", refuse)
    for method in ("sh", "exact", "auto"):
        res = run_diffuse(DiffuseOptions(tmp_path / "sky_angular.hdr", method=method, size=8,
                                         output=tmp_path / f"e_{method}.hdr", sh_out=tmp_path / f"{method}.json"))
        assert res.layout == "angular"
        np.testing.assert_allclose(res.map, np.pi, rtol=3e-3)
        assert res.sh["source"]["layout"] == "angular"


def test_auto_picks_sh_on_a_smooth_source_with_the_pixels_coefficients():
    img = _disk_image("angular", 128, _smooth)
    res = compute_irradiance(img, "auto", source_layout="angular", size=8)
    assert res.method == "sh" and res.order in (1, 2)
    k = (res.order + 1) ** 2
    np.testing.assert_allclose(res.radiance_coeffs, probe_sh_project(img, "angular", res.order)[:k], rtol=1e-12)
    exact = compute_irradiance(img, "exact", source_layout="angular", size=8).map
    assert (np.abs(res.map - exact) / exact.mean()).max() < 0.01


@pytest.mark.parametrize("layout", ["angular", "mirrorball", "cube"])
def test_coarse_grids_bin_pixel_blocks_as_well_as_pixels(layout):
    """Binning k × k pixel blocks for a coarse grid (auto's reference) keeps the power (to the
    block fit's 1e-6, test_diffuse_sources_blocks.py) and the exact irradiance of the grid to a
    small fraction of the tolerance."""
    from relightviewer.diffuse.exact import exact_irradiance
    from relightviewer.probe.layouts import latlong_directions

    ll = np.full((64, 128, 3), 0.4, np.float32)
    ll[18:20, 40:42] = 3e3  # a small sun
    img = convert_probe(ll, "latlong", layout, size=96 if layout == "cube" else 384)
    src = pixel_source(img, layout)
    blocks = scan_source(src, None, 16)[1]
    pixels = scan_source(src, None, 16, aggregate=False)[1]
    np.testing.assert_allclose(blocks.power.sum(axis=0), pixels.power.sum(axis=0), rtol=1e-6)
    dirs = latlong_directions(16)
    e_b = exact_irradiance(None, dirs, patches=blocks)
    e_p = exact_irradiance(None, dirs, patches=pixels)
    assert (np.abs(e_b - e_p) / e_p.mean()).max() < 2e-3
