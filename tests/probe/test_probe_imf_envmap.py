"""OpenEXR's envmap conventions (ImfEnvmap): pixel directions, resampling at the file boundary,
OpenEXR's own cube / lat-long pairs converted into each other, files OpenEXR reads back."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.imageio import read_image, read_image_info
from relightviewer.probe import imf_envmap as imf
from relightviewer.probe import layouts as L
from relightviewer.probe.convert import convert_probe
from relightviewer.probe.io import read_probe, write_probe
from relightviewer.tasks.convert import ConvertOptions, run_convert
from tests.probe.test_probe_convert import smooth_field

# ImfEnvmap.h's cube diagram: cube vertex k has x = +1 if k & 1, y = +1 if k & 2, z = +1 if k & 4
# (OpenEXR's frame); each face's tile shows (top-left, top-right, bottom-left, bottom-right).
_DIAGRAM = {0: (3, 7, 1, 5), 1: (6, 2, 4, 0), 2: (6, 7, 2, 3), 3: (0, 1, 4, 5), 4: (7, 6, 5, 4), 5: (2, 3, 0, 1)}


def _vertex(k: int) -> np.ndarray:
    exr = np.array([1.0 if k & 1 else -1.0, 1.0 if k & 2 else -1.0, 1.0 if k & 4 else -1.0]) / np.sqrt(3.0)
    return exr * [-1.0, 1.0, -1.0]  # OpenEXR's frame is ours turned 180° about +Y


def _reduced_error(a, b, k: int = 4) -> float:
    """The issue's measure: mean |a - b| / mean |b| after a k x k box reduction of both."""
    h, w = a.shape[0] // k * k, a.shape[1] // k * k
    ra = a[:h, :w].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3), dtype=np.float64)
    rb = b[:h, :w].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3), dtype=np.float64)
    return float(np.abs(ra - rb).mean() / np.abs(rb).mean())


def test_cube_pixels_follow_imfenvmap_diagram():
    n = 5
    d = imf.strip_directions(n).reshape(6, n, n, 3)
    for face, corners in _DIAGRAM.items():
        got = d[face][[0, 0, -1, -1], [0, -1, 0, -1]]
        np.testing.assert_allclose(got, np.stack([_vertex(k) for k in corners]), atol=1e-12, err_msg=str(face))
    # the centre of each tile looks along OpenEXR's +X, -X, +Y, -Y, +Z, -Z: our -X, +X, +Y, -Y, -Z, +Z
    axes = [(-1, 0, 0), (1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, -1), (0, 0, 1)]
    np.testing.assert_allclose(d[:, 2, 2], axes, atol=1e-12)
    # and the tiles are the strip layout's tiles (same orientation), sampled edge to edge
    for face, (_, _, fwd, right, up) in enumerate(L.CUBE_FILE_LAYOUTS["strip"][1]):
        f, r, u = (np.array(L._AX[q], float) for q in (fwd, right, up))
        s = np.linspace(-1.0, 1.0, n)
        e = f + s[None, :, None] * r - s[:, None, None] * u
        np.testing.assert_allclose(d[face], e / np.linalg.norm(e, axis=-1, keepdims=True), atol=1e-12)


def test_latlong_pixels_follow_imfenvmap():
    h = 9
    d = imf.latlong_directions(h)
    np.testing.assert_allclose(d[0], np.broadcast_to([0, 1, 0], (2 * h, 3)), atol=1e-12)  # first row: the zenith
    np.testing.assert_allclose(d[-1], np.broadcast_to([0, -1, 0], (2 * h, 3)), atol=1e-12)
    np.testing.assert_allclose(d[:, 0], d[:, -1], atol=1e-12)  # first and last columns: the same meridian
    np.testing.assert_allclose(d[4, 0], [0, 0, 1], atol=1e-12)  # ... behind the viewer
    w = 2 * h
    # OpenEXR's centre (longitude 0, its +Z) is our -Z; three quarters across is our +X
    np.testing.assert_allclose(imf.latlong_directions(h, w + 1)[4, w // 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(imf.latlong_directions(5, 9)[2, 6], [1, 0, 0], atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 7])
def test_direction_pixel_round_trips(n):
    d = imf.latlong_directions(n)
    x, y = imf.direction_to_latlong(d, n)
    yy, xx = np.mgrid[0 : n, 0 : 2 * n]
    inner = (yy > 0) & (yy < n - 1) & (xx > 0) & (xx < 2 * n - 1) if n > 2 else yy == yy
    if n > 1:
        np.testing.assert_allclose(x[inner], xx[inner], atol=1e-9)
        np.testing.assert_allclose(y, yy, atol=1e-9)
    d = imf.strip_directions(n)
    x, y = imf.direction_to_strip(d, n)
    np.testing.assert_allclose(imf.strip_directions(n)[np.rint(y).astype(int), np.rint(x).astype(int)], d,
                               atol=1e-9)  # fmt: skip  (edge pixels are shared by two faces)
    texel = convert_probe(L.cube_directions(n).astype(np.float32), "cube", "strip").astype(np.float64)
    x, y = imf.direction_to_strip(texel, n, centres="texel")
    yy, xx = np.mgrid[0 : 6 * n, 0:n]
    np.testing.assert_allclose(x, xx, atol=1e-5)
    np.testing.assert_allclose(y, yy, atol=1e-5)


def test_resampling_onto_our_grid_and_back():
    h = 48
    imf_ll = smooth_field(imf.latlong_directions(h))
    ours = imf.latlong_from_imf(imf_ll.copy())
    assert np.abs(ours / smooth_field(L.latlong_directions(h)) - 1).max() < 0.01
    back = imf.latlong_to_imf(ours)
    assert np.abs(back / imf_ll - 1).max() < 0.01
    n = 24
    imf_strip = smooth_field(imf.strip_directions(n))
    ours = imf.strip_from_imf(imf_strip.copy())
    texel = convert_probe(smooth_field(L.cube_directions(n)), "cube", "strip")
    assert np.abs(ours / texel - 1).max() < 0.01
    back = imf.strip_to_imf(ours)  # the face edges blend both faces: no seam
    assert np.abs(back / imf_strip - 1).max() < 0.01
    # without the neighbours' texels the edge pixels would hold the field half a texel inside
    assert np.abs(back / imf_strip - 1).max() < 0.5 * np.abs(texel[:, :1] / imf_strip[:, :1] - 1).max()


def test_bands_give_the_same_result(monkeypatch):
    rng = np.random.default_rng(3)
    ll = rng.uniform(0.1, 5.0, (20, 40, 3)).astype(np.float32)
    whole_from, whole_to = imf.latlong_from_imf(ll.copy()), imf.latlong_to_imf(ll)
    monkeypatch.setattr(imf, "_BAND", 3 * 40 * 3)  # three rows a band
    np.testing.assert_array_equal(imf.latlong_from_imf(ll.copy()), whole_from)
    np.testing.assert_array_equal(imf.latlong_to_imf(ll), whole_to)
    a = ll.copy()
    assert imf.latlong_from_imf(a) is a  # in place
    for rows in (1, 2, 7, 20):  # streamed in bands of any height: the same rows
        bands = (ll[r : r + rows] for r in range(0, 20, rows))
        np.testing.assert_array_equal(np.concatenate(list(imf.latlong_bands_to_imf(bands, 20))), whole_to)
    with pytest.raises(ValueError, match="19 rows, not 20"):
        list(imf.latlong_bands_to_imf([ll[:19]], 20))


def test_tagged_files_are_written_on_openexr_grid_and_read_back(tmp_path):
    h = 16
    ll = smooth_field(L.latlong_directions(h))
    write_probe(tmp_path / "l.exr", ll, "latlong", openexr_envmap=True)
    raw, info = read_image_info(tmp_path / "l.exr")
    assert info["envmap"] == "latlong"
    assert np.abs(raw / smooth_field(imf.latlong_directions(h)) - 1).max() < 0.01  # what OpenEXR reads
    back, layout = read_probe(tmp_path / "l.exr")
    # two linear interpolations on an 11° grid (the resampling is not lossless)
    assert layout == "latlong" and np.abs(back / ll - 1).max() < 0.03
    # untagged files are this project's grid, as they are
    write_probe(tmp_path / "u.exr", ll, "latlong")
    assert read_image_info(tmp_path / "u.exr")[1]["envmap"] is None
    np.testing.assert_array_equal(read_probe(tmp_path / "u.exr")[0], ll)


def test_probe_convert_to_cube_and_latlong_writes_openexr_envmaps(tmp_path):
    h = 32
    write_probe(tmp_path / "in.hdr", smooth_field(L.latlong_directions(h)), "latlong")
    assert main(["probe", "convert", str(tmp_path / "in.hdr"), "--to", "cube", "--size", "16",
                 "-o", str(tmp_path / "c.exr"), "-q"]) == 0  # fmt: skip
    raw, info = read_image_info(tmp_path / "c.exr")
    assert info["envmap"] == "cube" and raw.shape == (96, 16, 3)
    assert np.abs(raw / smooth_field(imf.strip_directions(16)) - 1).max() < 0.02
    # an envmap into an envmap: straight on OpenEXR's grids
    assert main(["probe", "convert", str(tmp_path / "c.exr"), "--to", "latlong", "--size", str(h),
                 "-o", str(tmp_path / "l.exr"), "-q"]) == 0  # fmt: skip
    raw, info = read_image_info(tmp_path / "l.exr")
    assert info["envmap"] == "latlong"
    assert np.abs(raw / smooth_field(imf.latlong_directions(h)) - 1).max() < 0.03  # a 16² cube, bilinear
    same = run_convert(ConvertOptions(tmp_path / "c.exr", to="strip", output=tmp_path / "c2.exr"))
    np.testing.assert_array_equal(read_image(tmp_path / "c2.exr"), read_image(tmp_path / "c.exr"))  # lossless
    assert same.image.shape == (96, 16, 3)


def _pair(shared_data, cube_name, ll_name):
    folder = shared_data / "cubemaps"
    return folder / cube_name, folder / ll_name


def test_kerner_pair_agrees_on_openexr_grids(shared_data, tmp_path):
    """probe convert KernerEnvCube.exr --to latlong agrees with KernerEnvLatLong.exr better than
    before ImfEnvmap's conventions (0.0257) and than ImfEnvmap's nearest look-up (0.041)."""
    cube_path, ll_path = _pair(shared_data, "KernerEnvCube.exr", "KernerEnvLatLong.exr")
    ll = read_image(ll_path)
    run_convert(ConvertOptions(cube_path, to="latlong", size=ll.shape[0], output=tmp_path / "k.exr"))
    out = read_image(tmp_path / "k.exr")
    err = _reduced_error(out, ll)
    assert err < 0.025
    assert _reduced_error(out, ll[:, ::-1]) > 10 * err  # orientation pinned


@pytest.mark.slow  # ~3-5 s on the shared VM: two 1024 x 512 <-> 6 x 256² conversions
def test_kerner_latlong_to_cube_agrees_on_openexr_grids_and_ours(shared_data, tmp_path):
    cube_path, ll_path = _pair(shared_data, "KernerEnvCube.exr", "KernerEnvLatLong.exr")
    cube = read_image(cube_path)
    run_convert(ConvertOptions(ll_path, to="strip", size=cube.shape[1], output=tmp_path / "c.exr"))
    assert _reduced_error(read_image(tmp_path / "c.exr"), cube) < 0.012  # 0.0222 before, 0.034 nearest
    # on our grid (both read through read_probe), the lat-long to the cube
    mine, _ = read_probe(ll_path)
    ref, _ = read_probe(cube_path)
    assert _reduced_error(convert_probe(mine, "latlong", "strip", size=cube.shape[1]), ref) < 0.012


def _orientation(shared_data, tmp_path, to: str, bound: float, mirror: float):
    """OrientationLatLong -> cube or OrientationCube -> lat-long as probe convert writes it, checked
    against the other file (below ``bound``, and ``mirror`` x worse against the flipped file)."""
    cube_path, ll_path = _pair(shared_data, "OrientationCube.exr", "OrientationLatLong.exr")
    src, ref = (ll_path, read_image(cube_path)) if to == "strip" else (cube_path, read_image(ll_path))
    size = ref.shape[1] if to == "strip" else ref.shape[0]
    run_convert(ConvertOptions(src, to=to, size=size, output=tmp_path / "out.exr"))
    out = read_image(tmp_path / "out.exr")
    err = _reduced_error(out, ref)
    assert err < bound
    assert _reduced_error(out, ref[::-1] if to == "strip" else ref[:, ::-1]) > mirror * err
    return cube_path, ll_path


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_orientation_pair_agrees_on_openexr_grids(shared_data, tmp_path):
    _orientation(shared_data, tmp_path, "strip", 0.0066, 10)  # before 0.0122, ImfEnvmap's nearest look-up 0.0066


@pytest.mark.slow  # ~5 s: a 512-face cube to a 1024 x 512 lat-long with 4 x 4 sub-samples
def test_orientation_cube_to_latlong_on_openexr_grids(shared_data, tmp_path):
    cube_path, ll_path = _orientation(shared_data, tmp_path, "latlong", 0.0050, 4)  # before 0.0119, nearest 0.0067
    # on our grid: both files read through read_probe
    mine, _ = read_probe(cube_path)
    ref, _ = read_probe(ll_path)
    assert _reduced_error(convert_probe(mine, "strip", "latlong", size=ref.shape[0]), ref) < 0.0050
