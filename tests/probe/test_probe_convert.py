"""Layouts and conversions: solid angles, orientation against OpenEXR's samples, round trips,
power conservation, seamless cube faces, rotation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.imageio import read_image
from relightviewer.probe import layouts as L
from relightviewer.probe.convert import (
    CUBE_FAMILY,
    LAYOUTS,
    convert_probe,
    cube_from_layout,
    cube_to_layout,
    layout_shape,
    layout_size,
    probe_power,
    rotate_probe,
    sample_probe,
    solid_angles,
    to_cube,
    to_latlong,
)
from relightviewer.probe.rotation import parse_rotation, rotation_angles, rotation_matrix


def smooth_field(d: np.ndarray) -> np.ndarray:
    """A smooth, strictly positive, colourful radiance field of unit directions (..., 3)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    r = 1.5 + 0.8 * y + 0.3 * x * z
    g = 1.2 + 0.5 * np.sin(2.0 * x) + 0.2 * z
    b = 1.0 + 0.4 * (x * x - y * z)
    return np.stack([r, g, b], axis=-1).astype(np.float32)


def layout_directions(layout: str, n: int) -> np.ndarray:
    """Pixel-centre directions of any layout (cube family through the GL cube)."""
    if layout == "latlong":
        return L.latlong_directions(n)
    if layout in L.DISK_LAYOUTS:
        return L.disk_directions(layout, n)[0]
    cube = L.cube_directions(n).astype(np.float32)
    return cube_to_layout(cube, layout).astype(np.float64) if layout not in ("cube", "faces") else cube


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("n", [1, 2, 3, 16, 33])
def test_solid_angles_sum_to_4pi(layout, n):
    omega = solid_angles(layout, n)
    assert omega.shape == layout_shape(layout, n)[:-1]
    assert np.all(omega >= 0)
    tol = 1e-3 if (layout == "angular" and n < 4) else 1e-6
    assert omega.sum() == pytest.approx(4 * np.pi, rel=tol)


@pytest.mark.parametrize("layout", ["angular", "mirrorball"])
def test_disk_direction_pixel_round_trip(layout):
    n = 40
    d, inside = L.disk_directions(layout, n)
    x, y = L.direction_to_disk(layout, d, n)
    xx, yy = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    assert np.allclose(x[inside], xx[inside], atol=1e-9)
    assert np.allclose(y[inside], yy[inside], atol=1e-9)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)


def test_disk_conventions():
    # angular: centre -Z, right +X, up +Y; mirror ball: centre reflects the camera (+Z), rim -Z
    assert np.allclose(L._disk_ab_to_direction("angular", np.array(0.0), np.array(0.0)), [0, 0, -1])
    assert np.allclose(L._disk_ab_to_direction("angular", np.array(0.5), np.array(0.0)), [1, 0, 0])
    assert np.allclose(L._disk_ab_to_direction("angular", np.array(0.0), np.array(0.5)), [0, 1, 0])
    assert np.allclose(L._disk_ab_to_direction("mirrorball", np.array(0.0), np.array(0.0)), [0, 0, 1])
    s = np.sqrt(0.5)
    assert np.allclose(L._disk_ab_to_direction("mirrorball", np.array(s), np.array(0.0)), [1, 0, 0])
    assert np.allclose(L._disk_ab_to_direction("mirrorball", np.array(0.0), np.array(1.0)), [0, 0, -1], atol=1e-6)


@pytest.mark.parametrize("layout", ["cross-h", "cross-v", "strip"])
def test_cube_file_layouts_are_lossless_permutations(layout):
    cube = np.random.default_rng(1).random((6, 5, 5, 3), dtype=np.float32)
    img = cube_to_layout(cube, layout)
    assert img.shape == layout_shape(layout, 5)
    assert layout_size(img, layout) == 5
    assert np.array_equal(cube_from_layout(img, layout), cube)
    assert np.array_equal(convert_probe(img, layout, "cube"), cube)


@pytest.mark.parametrize("layout", ["cross-h", "cross-v"])
def test_crosses_are_continuous_across_tile_edges(layout):
    """Every tile boundary of a cross joins neighbouring cube texels (pins tile orientation)."""
    n = 16
    dirs = layout_directions(layout, n)
    filled = np.linalg.norm(dirs, axis=-1) > 0.5
    texel = np.pi / 2 / n
    for axis in (0, 1):
        for k in range(n, dirs.shape[axis], n):
            a = np.take(dirs, k - 1, axis=axis)
            b = np.take(dirs, k, axis=axis)
            both = np.take(filled, k - 1, axis=axis) & np.take(filled, k, axis=axis)
            if not both.any():
                continue
            ang = np.arccos(np.clip((a[both] * b[both]).sum(-1), -1, 1))
            assert ang.max() < 1.6 * texel, (layout, axis, k)


def test_cross_centre_is_the_default_view():
    h = layout_directions("cross-h", 8)
    assert h[12, 12] @ [0, 0, -1] > 0.95  # middle of the second tile: -Z
    assert h[12, 4] @ [-1, 0, 0] > 0.95 and h[12, 20] @ [1, 0, 0] > 0.95 and h[12, 28] @ [0, 0, 1] > 0.95
    assert h[4, 12] @ [0, 1, 0] > 0.95 and h[20, 12] @ [0, -1, 0] > 0.95
    assert h[0, 12] @ [0, 0, 1] > 0.5  # the top of +Y looks towards the back
    v = layout_directions("cross-v", 8)
    assert v[12, 12] @ [0, 0, -1] > 0.95  # centre of the middle tile looks along -Z
    assert v[4, 12] @ [0, 1, 0] > 0.95  # top tile: +Y
    assert v[28, 12] @ [0, 0, 1] > 0.95  # bottom tile: +Z (back)


def _kerner(shared_data):
    cube = read_image(shared_data / "cubemaps" / "KernerEnvCube.exr")
    ll = read_image(shared_data / "cubemaps" / "KernerEnvLatLong.exr")
    return cube, ll


def _blurred_error(a, b):
    return float(np.abs(gaussian_filter(a, (2, 2, 0)) - gaussian_filter(b, (2, 2, 0))).mean() / np.abs(b).mean())


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_kerner_strip_to_latlong_matches_openexr_latlong(shared_data):
    cube, ll = _kerner(shared_data)
    out = to_latlong(cube, "strip", ll.shape[0])
    assert out.shape == ll.shape
    err = _blurred_error(out, ll)
    assert err < 0.04
    # the orientation is pinned: a mirrored or half-turned map is far worse
    assert _blurred_error(out, ll[:, ::-1]) > 10 * err
    assert _blurred_error(out, np.roll(ll, ll.shape[1] // 2, axis=1)) > 10 * err
    # and back
    back = convert_probe(ll, "latlong", "strip", size=cube.shape[1])
    assert _blurred_error(back, cube) < 0.04


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_orientation_cube_matches_orientation_latlong(shared_data):
    cube = read_image(shared_data / "cubemaps" / "OrientationCube.exr")
    ll = read_image(shared_data / "cubemaps" / "OrientationLatLong.exr")
    out = to_latlong(cube, "strip", ll.shape[0])
    err = _blurred_error(out, ll)
    assert err < 0.015
    assert _blurred_error(out, ll[:, ::-1]) > 4 * err


def test_latlong_cube_latlong_round_trip_smooth_map():
    h = 64
    ll = smooth_field(L.latlong_directions(h))
    cube = to_cube(ll, "latlong", 48)
    assert cube.shape == (6, 48, 48, 3)
    assert np.abs(cube / smooth_field(L.cube_directions(48)) - 1).max() < 0.01
    back = to_latlong(cube, "cube", h)
    assert np.abs(back / ll - 1).max() < 0.01


@pytest.mark.parametrize("dst", ["angular", "mirrorball", "cross-v", "strip"])
def test_round_trip_through_every_layout(dst):
    h = 48
    ll = smooth_field(L.latlong_directions(h))
    mid = convert_probe(ll, "latlong", dst, size=96 if dst in L.DISK_LAYOUTS else 32)
    back = convert_probe(mid, dst, "latlong", size=h)
    rel = np.abs(back / ll - 1)
    # the mirror ball squeezes -Z into its rim: judge it away from the blind spot
    if dst == "mirrorball":
        rel = rel[:, h // 2 : 3 * h // 2] if False else rel[L.latlong_directions(h)[..., 2] > -0.8]
    assert np.quantile(rel, 0.99) < 0.01
    assert rel.max() < 0.03


def test_cube_sampling_is_seamless_at_edges_and_corners():
    n = 16
    cube = smooth_field(L.cube_directions(n))
    # directions exactly on face edges and near corners
    t = np.linspace(-1, 1, 41)
    edges = [np.stack([np.ones_like(t), t, np.full_like(t, s)], -1) for s in (-1, 1)]
    edges += [np.stack([t, np.ones_like(t), np.full_like(t, 0.999)], -1)]
    d = np.concatenate(edges)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    got = sample_probe(cube, "cube", d)
    interior = np.stack([np.ones_like(t), 0.5 * t, 0.3 * t], -1)
    interior /= np.linalg.norm(interior, axis=-1, keepdims=True)
    err_edge = np.abs(got / smooth_field(d) - 1).max()
    err_int = np.abs(sample_probe(cube, "cube", interior) / smooth_field(interior) - 1).max()
    assert err_edge < 0.01
    assert err_edge < 4 * err_int + 2e-3


def test_latlong_sampling_wraps_seam_and_poles():
    h = 32
    ll = smooth_field(L.latlong_directions(h))
    d = np.array([[0, 0, 1.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [1e-3, 1.0, 1e-3], [-1e-4, 0, 1]])
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    assert np.abs(sample_probe(ll, "latlong", d) / smooth_field(d) - 1).max() < 0.01


@pytest.mark.slow  # 3-5 s on the 2-core VM (2026-12-21)
def test_power_preserved_on_sun_probe(shared_data):
    ll = read_image(shared_data / "probes" / "rooitou_park_1k.hdr")
    assert ll.max() > 60000  # the sun
    p0 = probe_power(ll, "latlong")
    for dst, n in [("cube", 32), ("cube", 100), ("latlong", 64), ("angular", 128), ("mirrorball", 96), ("strip", 16)]:
        out = convert_probe(ll, "latlong", dst, size=n)
        p = probe_power(out, dst)
        assert np.abs(p / p0 - 1).max() < 0.005, (dst, n, p / p0)
    # rotated, and from a cube source
    cube = to_cube(ll, "latlong", 128, rotation=(30, 10, 5))
    assert np.abs(probe_power(cube, "cube") / p0 - 1).max() < 0.005
    small = to_latlong(cube, "cube", 32)
    assert np.abs(probe_power(small, "latlong") / p0 - 1).max() < 0.005


def test_without_peak_split_the_sun_power_drifts(shared_data):
    """The peak splat is what keeps the sun's power: with it disabled the error is larger."""
    ll = read_image(shared_data / "probes" / "rooitou_park_1k.hdr")
    p0 = probe_power(ll, "latlong")
    errs = []
    for ratio in (16.0, np.inf):
        out = convert_probe(ll, "latlong", "cube", size=32, peak_ratio=ratio)
        errs.append(np.abs(probe_power(out, "cube") / p0 - 1).max())
    assert errs[0] < errs[1]


def test_white_furnace_every_layout():
    ones = np.ones((16, 32, 3), np.float32)
    for dst in LAYOUTS:
        out = convert_probe(ones, "latlong", dst, size=24)
        omega = solid_angles(dst, 24)
        inside = omega > 1e-9 * omega.max()  # the mirror ball's closed form leaves ~1e-16 sr outside
        assert np.allclose(out[inside], 1.0, atol=1e-5), dst
        assert np.all(out[~inside] == 0), dst


def test_rotation_moves_features_as_documented():
    r = rotation_matrix(90, 0, 0)
    assert np.allclose(r @ [0, 0, -1], [-1, 0, 0])
    assert np.allclose(rotation_matrix(0, 90, 0) @ [0, 0, -1], [0, 1, 0])
    assert np.allclose(rotation_matrix(0, 0, 90) @ [1, 0, 0], [0, 1, 0])
    m = rotation_matrix(37, -21, 64)
    assert np.allclose(m @ m.T, np.eye(3))
    assert np.allclose(rotation_angles(m), (37, -21, 64))
    # a bright spot at -Z (lat-long centre) moves to -X (u = 0.25) with yaw +90
    h = 32
    ll = np.ones((h, 2 * h, 3), np.float32)
    ll[h // 2 - 1 : h // 2 + 1, h - 1 : h + 1] = 100.0
    out = rotate_probe(ll, "latlong", (90, 0, 0))
    y, x = np.unravel_index(np.argmax(out[..., 0]), out.shape[:2])
    assert abs(x + 0.5 - 0.25 * 2 * h) <= 1.5 and abs(y + 0.5 - h / 2) <= 1.5
    assert np.abs(probe_power(out, "latlong") / probe_power(ll, "latlong") - 1).max() < 0.005


def test_rotation_round_trip_is_near_identity():
    h = 48
    ll = smooth_field(L.latlong_directions(h))
    there = rotate_probe(ll, "latlong", (40, 25, -10))
    expect = smooth_field(L.latlong_directions(h) @ rotation_matrix(40, 25, -10))
    assert np.abs(there / expect - 1).max() < 0.01
    back = convert_probe(
        convert_probe(ll, "latlong", "cube", 48, rotation=(0, 0, 30)), "cube", "latlong", h, rotation=(0, 0, -30)
    )
    assert np.abs(back / ll - 1).max() < 0.015


def test_parse_rotation():
    assert parse_rotation("90") == (90.0, 0.0, 0.0)
    assert parse_rotation("1, 2,3") == (1.0, 2.0, 3.0)
    for bad in ("a", "1,2,3,4", "nan", ""):
        with pytest.raises(InputError):
            parse_rotation(bad)


def test_tiny_and_bad_inputs():
    tiny = np.full((1, 2, 3), 2.0, np.float32)
    for dst in LAYOUTS:
        out = convert_probe(tiny, "latlong", dst, size=1)
        assert np.isfinite(out).all()
    with pytest.raises(ShapeMismatchError):
        convert_probe(np.ones((10, 10, 3)), "latlong", "cube")
    with pytest.raises(InputError):
        convert_probe(np.ones((4, 8, 3)), "latlong", "hexagon")
    bad = np.ones((4, 8, 3), np.float32)
    bad[0, 0, 0] = np.nan
    with pytest.raises(InputError):
        convert_probe(bad, "latlong", "cube")
    with pytest.raises(InputError):
        convert_probe(np.ones((4, 8, 3)), "latlong", "cube", size=0)
    with pytest.raises(InputError, match=r"probe: 1 non-finite value \(NaN or inf\)"):
        probe_power(bad, "latlong")
    with pytest.raises(InputError, match="probe must hold real numbers"):
        convert_probe(np.ones((4, 8, 3), bool), "latlong", "cube")
    with pytest.raises(InputError, match="empty"):
        convert_probe(np.ones((0, 0, 3)), "latlong", "cube")
    with pytest.warns(RuntimeWarning, match="probe: 1 non-finite value .* set to 0"):
        fixed = convert_probe(bad, "latlong", "latlong", finite="repair")
    assert fixed[0, 0, 0] == 0 and np.isfinite(fixed).all()


def test_integer_probes_are_converted_as_values():
    codes = np.full((8, 16, 3), 200, np.uint8)
    out = convert_probe(codes, "latlong", "cube", size=4)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, 200.0, rtol=1e-6)


@pytest.mark.parametrize("src, dst", [("latlong", "cube"), ("cube", "latlong"), ("cross-h", "cube"),
                                      ("cross-h", "strip"), ("cross-h", "latlong"), ("strip", "angular")])
def test_convert_scans_the_input_once(src, dst, monkeypatch):
    import relightviewer.validate as V

    image = convert_probe(np.random.default_rng(1).random((16, 32, 3), dtype=np.float32), "latlong", src)
    scans = []
    real = V._count_nonfinite
    monkeypatch.setattr(V, "_count_nonfinite", lambda a: scans.append(a.shape) or real(a))
    convert_probe(image, src, dst)
    assert scans == [image.shape]
    scans.clear()
    convert_probe(image, src, dst, finite="allow")
    assert scans == []


def test_default_size_keeps_resolution():
    ll = np.ones((64, 128, 3), np.float32)
    assert convert_probe(ll, "latlong", "cube").shape == (6, 32, 32, 3)
    assert convert_probe(ll, "latlong", "angular").shape == (128, 128, 3)
    assert convert_probe(np.ones((6, 16, 16, 3)), "cube", "latlong").shape == (32, 64, 3)


def test_cube_family_names():
    assert set(CUBE_FAMILY) <= set(LAYOUTS)


try:
    from hypothesis import given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover
    given = None

if given is not None:

    @settings(max_examples=20, deadline=None)
    @given(
        seed=st.integers(0, 2**31 - 1),
        src=st.sampled_from(["latlong", "cube", "angular", "mirrorball", "cross-v"]),
        dst=st.sampled_from(["latlong", "cube", "angular", "mirrorball", "strip"]),
        n_out=st.integers(8, 40),
        rotate=st.booleans(),
    )
    def test_power_conserved_property(seed, src, dst, n_out, rotate):
        """Random sky + a few suns 10⁴–10⁵ × brighter, any layout pair, any rotation: when the
        output has at least 8 pixels a side, Σ L Ω is conserved to 0.5 % (up- or downsampling)."""
        rng = np.random.default_rng(seed)
        h = 32
        d = L.latlong_directions(h)
        sky = smooth_field(d) * (0.5 + rng.random((h, 2 * h, 1), dtype=np.float32))
        for _ in range(rng.integers(1, 4)):
            sky[rng.integers(0, h), rng.integers(0, 2 * h)] *= 10 ** rng.uniform(4, 5)
        n_src = {"latlong": h, "cube": 16, "angular": 64, "mirrorball": 64, "cross-v": 16}[src]
        img = sky if src == "latlong" else convert_probe(sky, "latlong", src, size=n_src)
        p0 = probe_power(img, src)
        rotation = tuple(rng.uniform(-180, 180, 3)) if rotate else None
        out = convert_probe(img, src, dst, size=n_out, rotation=rotation)
        assert np.isfinite(out).all() and out.min() >= 0
        assert np.abs(probe_power(out, dst) / p0 - 1).max() < 0.005
