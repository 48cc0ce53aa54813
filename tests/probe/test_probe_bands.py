"""Band-wise processing (issue #17: a 16384×8192 probe in 2 GB) gives the one-shot results.

Every banded path is forced down to bands of one or a few rows on tiny probes and compared with
the same computation in one band (or with the former whole-image formula it replaced).
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.diffuse import exact as E
from relightviewer.diffuse import sh as S
from relightviewer.diffuse import sun as SUN
from relightviewer.errors import InputError
from relightviewer.imageio import exr as X
from relightviewer.imageio import rgbe as R


def sky(h: int, seed: int = 0, sun: tuple[int, int] | None = (5, 7)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = (0.4 + 0.3 * rng.random((h, 2 * h, 3))).astype(np.float32)
    img[: h // 2] *= 2.0
    if sun is not None:
        y, x = sun
        img[y, x] = 8e4
        img[y, (x + 1) % (2 * h)] = 2e4
        img[(y + 1) % h, x] = 1e4
    return img


def _old_detect(arr, min_contrast=1000.0, region_fraction=0.01, max_solid_angle=5e-3, min_power_fraction=0.01):
    """The whole-image detection that the banded one replaced (full luminance, float64 median,
    labels over the whole rolled image)."""
    from scipy import ndimage

    height, width = arr.shape[:2]
    y = arr.astype(np.float64) @ E.LUMINANCE
    py, px = np.unravel_index(int(np.argmax(y)), y.shape)
    peak = float(y[py, px])
    if peak < min_contrast * float(np.median(y)):
        return None
    shift = width // 2 - px
    labels, _ = ndimage.label(np.roll(y, shift, axis=1) >= region_fraction * peak, structure=np.ones((3, 3), bool))
    region = np.roll(labels == labels[py, (px + shift) % width], -shift, axis=1)
    s2, cs, band, sphi, cphi, dphi = E.latlong_pixel_moments(height, width)
    sa = np.broadcast_to((band * dphi)[:, None], (height, width))
    return region, float(sa[region].sum()), peak


@pytest.mark.parametrize("where", [(5, 7), (1, 0), (14, 31), (8, 0)])
def test_sun_bands_equal_whole_image(where):
    img = sky(16, sun=where)
    old = _old_detect(img)
    assert old is not None
    whole = SUN._detect(img, 1000.0, 0.01, 5e-3, 0.01, rows=10**6)
    for rows in (1, 2, 3):
        got = SUN._detect(img, 1000.0, 0.01, 5e-3, 0.01, rows=rows)
        info, (w0, region) = got
        full = np.zeros(img.shape[:2], bool)
        full[w0 : w0 + region.shape[0]] = region
        assert np.array_equal(full, old[0])
        assert info.solid_angle == pytest.approx(old[1], rel=1e-12)
        assert info.peak == old[2]
        for name in ("direction", "irradiance", "fill"):
            np.testing.assert_allclose(getattr(info, name), getattr(whole[0], name), rtol=1e-12)
        assert info.power_fraction == pytest.approx(whole[0].power_fraction, rel=1e-12)


def test_sun_band_median_is_the_median():
    rng = np.random.default_rng(3)
    for count in (7, 8, 64):  # odd and even counts
        img = rng.random((count, 1, 3)).astype(np.float32) * 10.0 - 1.0  # negative values too
        y = img.astype(np.float64) @ E.LUMINANCE
        hist = np.zeros(1 << 16, np.int64)
        for _, yb in SUN._luminance_bands(img, 3):
            hist += np.bincount((SUN._order_keys(yb).reshape(-1) >> np.uint32(16)).astype(np.int64), minlength=1 << 16)
        got = SUN._band_median(img, 3, hist, count)
        assert got == pytest.approx(float(np.median(y.astype(np.float32))), rel=1e-7)


def test_split_sun_in_place_fills_the_same_pixels():
    img = sky(16)
    copy, info = SUN.split_sun(img)
    same, info2 = SUN.split_sun(img, copy=False)
    assert same is img and np.array_equal(copy, same)
    assert info.pixels == info2.pixels and np.max(same) < 10.0


def test_sh_projection_bands_equal_one_band():
    img = sky(24)
    one = S._sh_project(img, 4, rows_per_chunk=10**6)
    for rows in (1, 5):
        np.testing.assert_allclose(S._sh_project(img, 4, rows_per_chunk=rows), one, rtol=1e-12, atol=1e-9)


def test_sh_projection_factors_banded(monkeypatch):
    S._projection_factors.cache_clear()
    whole = [a.copy() for a in S._projection_factors(20, 40, 4)]
    S._projection_factors.cache_clear()
    monkeypatch.setattr(S, "_FACTOR_VALUES", 1)  # one row a band
    banded = S._projection_factors(20, 40, 4)
    S._projection_factors.cache_clear()
    for a, b in zip(whole, banded):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("source_height", [None, 8, 4])
def test_patches_bands_equal_one_band(source_height):
    img = sky(32)
    one = E._latlong_patches(img, source_height, rows_per_chunk=10**6)
    for rows in (1, 3, 8):  # within one patch row (f = 4, 8) and whole patch rows
        got = E._latlong_patches(img, source_height, rows_per_chunk=rows)
        np.testing.assert_allclose(got.power, one.power, rtol=1e-12)
        np.testing.assert_allclose(got.moment, one.moment, rtol=1e-11, atol=1e-15)
        np.testing.assert_allclose(got.directions, one.directions, rtol=1e-10, atol=1e-12)


def test_patch_grid_over_the_budget_is_refused(monkeypatch):
    monkeypatch.setenv("RELIGHTVIEWER_MEMORY_LIMIT", "64K")
    with pytest.raises(InputError, match="over the memory budget"):
        E._latlong_patches(sky(32), None)
    E._latlong_patches(sky(32), 8)  # 16x8 patches fit


def test_rgbe_banded_write_and_mapped_read(tmp_path, monkeypatch):
    img = sky(24)
    R.write_rgbe(tmp_path / "one.hdr", img)
    monkeypatch.setattr(R, "_BAND_BYTES", 2000)  # bands of a row or two
    R.write_rgbe(tmp_path / "bands.hdr", img)
    assert (tmp_path / "one.hdr").read_bytes() == (tmp_path / "bands.hdr").read_bytes()
    whole, _ = R.decode_rgbe_bytes((tmp_path / "one.hdr").read_bytes())
    released = []
    import mmap

    with open(tmp_path / "bands.hdr", "rb") as f:
        mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        release = R._releaser(mm)
        mapped, _ = R.decode_rgbe_bytes(mm, "bands.hdr", _release=lambda pos: (released.append(pos), release(pos)))
    assert np.array_equal(whole, mapped) and len(released) >= 1


def test_rgbe_bands_refuse_nonfinite_and_leave_nothing(tmp_path):
    bad = np.full((2, 16, 3), np.inf, np.float32)
    with pytest.raises(InputError):
        R.write_rgbe_bands(tmp_path / "x.hdr", 4, 16, [np.ones((2, 16, 3), np.float32), bad])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("half", [False, True])
def test_exr_banded_write_and_read(tmp_path, monkeypatch, half):
    img = sky(16, sun=None)
    X.write_exr(tmp_path / "one.exr", img, half=half, envmap="latlong")
    X.write_exr_bands(tmp_path / "bands.exr", 16, 32, (img[y : y + 3] for y in range(0, 16, 3)), half=half,
                      envmap="latlong")  # fmt: skip
    a, ia = X.read_exr(tmp_path / "one.exr")
    monkeypatch.setattr(X, "_BANDED_ABOVE", 0)
    monkeypatch.setattr(X, "_BAND_BYTES", 500)  # one row a band
    b, ib = X.read_exr(tmp_path / "bands.exr")
    assert np.array_equal(a, b)
    assert ia == ib and ib["envmap"] == "latlong"


def test_large_exr_write_goes_in_bands(tmp_path, monkeypatch):
    img = sky(16, sun=None)
    X.write_exr(tmp_path / "one.exr", img, envmap="latlong")
    monkeypatch.setattr(X, "_BANDED_ABOVE", 0)
    monkeypatch.setattr(X, "_BAND_BYTES", 1000)
    X.write_exr(tmp_path / "bands.exr", img, envmap="latlong")
    monkeypatch.setattr(X, "_BANDED_ABOVE", 1 << 40)
    a, ia = X.read_exr(tmp_path / "one.exr")
    b, ib = X.read_exr(tmp_path / "bands.exr")
    assert np.array_equal(a, b) and ia == ib


# ---- conversions: band by band into the writer ------------------------------------------------

from relightviewer.probe import convert as C  # noqa: E402
from relightviewer.probe.io import face_paths, write_probe, write_probe_bands, writes_in_bands  # noqa: E402


@pytest.mark.parametrize(("dst", "n", "rotation"), [
    ("faces", 8, None), ("cross-v", 8, None), ("cross-h", 6, (10, 20, 30)), ("strip", 4, None),
    ("latlong", 8, None), ("angular", 20, None), ("mirrorball", 17, (40, 0, 0)),
])  # fmt: skip
def test_conversion_bands_equal_the_whole_output(dst, n, rotation):
    img = sky(32)
    whole = C.convert_probe(img, "latlong", dst, size=n, rotation=rotation)
    conv = C.convert_probe_bands(img, "latlong", dst, size=n, rotation=rotation)
    if dst == "faces":
        got = np.stack([np.concatenate(list(conv.bands(rows=3, face=f))) for f in range(6)])
    else:
        got = np.concatenate(list(conv.bands(rows=5)))
    assert got.shape == whole.shape == conv.file_shape()
    np.testing.assert_allclose(got, whole, rtol=1e-4, atol=1e-6)  # cv2's and numpy's bilinear taps
    assert np.max(whole) > 100.0  # the splatted sun is in both


def test_overwrite_input_gives_the_same_probe():
    img = sky(32)
    kept = img.copy()
    ref = C.convert_probe(img, "latlong", "latlong", size=8)
    got = C.convert_probe(img, "latlong", "latlong", size=8, overwrite_input=True)  # halved in place
    np.testing.assert_array_equal(got, ref)
    assert not np.array_equal(img, kept)  # it did use the input's buffer
    np.testing.assert_array_equal(C.convert_probe(kept, "latlong", "cube", size=8), C.convert_probe(
        kept.copy(), "latlong", "cube", size=8, overwrite_input=True))


def test_seam_and_pole_taps_match_a_padded_image():
    rng = np.random.default_rng(5)
    img = rng.random((6, 12, 3)).astype(np.float32)
    h, w = img.shape[:2]
    pad = np.empty((h + 2, w + 2, 3), np.float32)  # the padded copy the source used to make
    pad[1:-1, 1:-1] = img
    pad[0, 1:-1] = np.roll(img[0], -(w // 2), axis=0)
    pad[-1, 1:-1] = np.roll(img[-1], -(w // 2), axis=0)
    pad[:, 0], pad[:, -1] = pad[:, -2], pad[:, 1]
    x = rng.uniform(0.5, w + 0.5 - 1e-9, 5000)
    y = rng.uniform(0.5, h + 0.5 - 1e-9, 5000)
    ref = C._gather_bilinear(pad.reshape(-1, 3), w + 2, x, y)
    np.testing.assert_array_equal(C._wrap_gather(img, x - 1.0, y - 1.0), ref)
    np.testing.assert_allclose(C._latlong_bilinear(img, x - 1.0, y - 1.0), ref, atol=2e-2)  # cv2: 1/32-px weights


@pytest.mark.parametrize(("suffix", "dst"), [(".hdr", "cross-v"), (".hdr", "faces"), (".exr", "faces"),
                                             (".exr", "angular")])  # fmt: skip
def test_streamed_file_equals_the_whole_write(tmp_path, suffix, dst):
    img = sky(32)
    assert writes_in_bands(tmp_path / f"a{suffix}", dst)
    whole = C.convert_probe(img, "latlong", dst, size=8)
    write_probe(tmp_path / f"whole{suffix}", whole, dst)
    written = write_probe_bands(tmp_path / f"bands{suffix}", C.convert_probe_bands(img, "latlong", dst, size=8), dst)
    from relightviewer.imageio import read_image

    pairs = zip(face_paths(tmp_path / f"whole{suffix}"), written) if dst == "faces" else [
        (tmp_path / f"whole{suffix}", written[0])]  # fmt: skip
    for a, b in pairs:
        np.testing.assert_allclose(read_image(a), read_image(b), rtol=1e-4, atol=1e-6)
        if suffix == ".hdr":
            assert a.read_bytes() == b.read_bytes()


def test_what_is_streamed(tmp_path):
    assert not writes_in_bands(tmp_path / "a.exr", "strip", envmap="cube")  # only half= streams
    for name, dst in (("a.exr", "latlong"), ("a.exr", "strip"), ("a.png", "cross-v"), ("a.jpg", "faces"),
                      ("a.pfm", "latlong")):
        assert writes_in_bands(tmp_path / name, dst)  # tests/probe/test_probe_convert_stream.py


def test_tile_band_maps_are_rows_of_the_tile_maps():
    from relightviewer.probe import layouts as L

    for layout, (_, tiles) in L.CUBE_FILE_LAYOUTS.items():
        for _, _, f, r, u in tiles:
            for n in (1, 3, 8):
                face, rows, cols = L.tile_index_maps(f, r, u, n)
                for r0, r1 in ((0, n), (1, min(n, 3))):
                    if r0 < r1:
                        got = C._tile_band_maps(f, r, u, n, r0, r1)
                        assert got[0] == face, layout
                        np.testing.assert_array_equal(got[1], rows[r0:r1])
                        np.testing.assert_array_equal(got[2], cols[r0:r1])
