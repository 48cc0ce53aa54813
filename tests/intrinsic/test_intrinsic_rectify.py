"""Four-point homography and filtered rectification."""

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.intrinsic.rectify import (
    apply_homography,
    default_size,
    homography,
    parse_corners,
    parse_size,
    rectify,
)


def test_homography_maps_the_four_points():
    src = np.array([[10.0, 20.0], [300.0, 5.0], [320.0, 240.0], [-5.0, 200.0]])
    dst = np.array([[0.0, 0.0], [256.0, 0.0], [256.0, 128.0], [0.0, 128.0]])
    h = homography(src, dst)
    x, y = apply_homography(h, src[:, 0], src[:, 1])
    np.testing.assert_allclose(np.stack([x, y], 1), dst, atol=1e-9)


def test_identity_and_exact_area_filter():
    img = np.arange(12.0).reshape(3, 4)
    np.testing.assert_allclose(rectify(img, [0, 0, 4, 0, 4, 3, 0, 3], (4, 3)), img)
    tex = np.random.default_rng(0).random((20, 30, 3)).astype(np.float32)
    big = np.repeat(np.repeat(tex, 8, axis=0), 8, axis=1)
    out = rectify(big, [0, 0, 240, 0, 240, 160, 0, 160], (30, 20))
    np.testing.assert_allclose(out, tex, atol=1e-6)  # 8x8 samples per texel = the block mean


def _render_photo(tex, corners, shape):
    """A synthetic photo of a planar texture seen in perspective (4x4 supersampled forward model)."""
    th, tw = tex.shape[:2]
    h = homography(corners, [[0, 0], [tw, 0], [tw, th], [0, th]])  # photo -> texture
    acc = np.zeros((*shape, tex.shape[2]))
    for oy in (np.arange(4) + 0.5) / 4:
        for ox in (np.arange(4) + 0.5) / 4:
            y, x = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
            u, v = apply_homography(h, x + ox, y + oy)
            iu = np.clip(np.floor(u).astype(int), 0, tw - 1)
            iv = np.clip(np.floor(v).astype(int), 0, th - 1)
            acc += tex[iv, iu]
    return acc / 16


def test_perspective_round_trip():
    # A smooth texture photographed in perspective, rectified back.
    v, u = np.mgrid[0:48, 0:64] + 0.5
    tex = np.stack([0.5 + 0.4 * np.sin(u / 9.0), 0.5 + 0.4 * np.cos(v / 7.0), 0.3 + 0.002 * u * v / 10], -1)
    corners = np.array([[40.0, 30.0], [230.0, 55.0], [220.0, 170.0], [55.0, 200.0]])
    photo = _render_photo(tex, corners, (220, 260))
    out, cov = rectify(photo, corners, (64, 48), return_coverage=True)
    assert np.all(cov == 1.0)
    assert np.abs(out - tex)[2:-2, 2:-2].max() < 0.03


def test_minification_is_antialiased():
    yy, xx = np.mgrid[0:600, 0:600]
    checker = ((yy + xx) % 2).astype(np.float32)
    corners = [0, 0, 600, 0, 600, 600, 0, 600]
    filtered = rectify(checker, corners, (70, 70))
    aliased = rectify(checker, corners, (70, 70), samples=1)
    assert np.abs(filtered - 0.5).max() < 0.03
    assert np.abs(aliased - 0.5).max() > 0.2


def test_outside_the_photo_is_fill_with_zero_coverage():
    img = np.ones((10, 10, 3), np.float32)
    out, cov = rectify(img, [-10, 0, 10, 0, 10, 10, -10, 10], (20, 10), fill=-1.0, return_coverage=True)
    assert np.all(out[:, :9] == -1.0) and np.all(cov[:, :9] == 0)
    assert np.allclose(out[:, 11:], 1.0) and np.all(cov[:, 11:] == 1)


def test_bad_corners_and_sizes():
    img = np.ones((10, 10))
    with pytest.raises(InputError, match="collinear"):
        rectify(img, [0, 0, 5, 5, 10, 10, 0, 10], (4, 4))
    with pytest.raises(InputError, match="convex"):
        rectify(img, [0, 0, 10, 0, 0, 10, 10, 10], (4, 4))  # TL, TR, BL, BR: a bow tie
    with pytest.raises(InputError):
        rectify(img, [0, 0, 10, 0, 10, 10], (4, 4))
    with pytest.raises(InputError):
        rectify(img, [0, 0, 10, 0, 10, 10, 0, 10], (0, 4))


def test_parsers():
    np.testing.assert_array_equal(parse_corners("1,2,3,4,5,6,7,8"), [[1, 2], [3, 4], [5, 6], [7, 8]])
    assert parse_size("640x480") == (640, 480)
    for bad in ("1,2,3", "a,b,c,d,e,f,g,h"):
        with pytest.raises(InputError):
            parse_corners(bad)
    for bad in ("640", "0x10", "axb"):
        with pytest.raises(InputError):
            parse_size(bad)
    assert default_size([[0, 0], [100, 0], [100, 50], [0, 50]]) == (100, 50)
