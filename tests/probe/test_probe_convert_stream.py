"""Streamed ``probe convert`` outputs equal the whole-image outputs bit for bit (#17: a 16384×8192
probe through convert in 2 GB).

8-bit pictures (tone-mapped with one auto exposure metered on the whole image), OpenEXR
lat-longs on ImfEnvmap's grid and PFM are written band by band by
:func:`relightviewer.probe.io.stream_probe`; each is compared with what the whole-image path
(``convert_probe`` → ``tonemap_output`` → ``write_probe(openexr_envmap=True)``) writes, with
bands of a few rows forced and the 8-bit codes spooled to disk.
"""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.imageio import read_exr
from relightviewer.probe import convert as C
from relightviewer.probe import io as P
from relightviewer.tasks.ldr_output import ToneMapping, tonemap_output


def sky(h: int, seed: int = 0) -> np.ndarray:
    """A lat-long sky with noise and a three-pixel sun of 8e4 (peaks split and splatted)."""
    rng = np.random.default_rng(seed)
    img = (0.4 + 0.3 * rng.random((h, 2 * h, 3))).astype(np.float32)
    img[: h // 2] *= 2.0
    img[5, 7], img[5, 8], img[6, 7] = 8e4, 2e4, 1e4
    return img


def _whole(tmp_path, img, dst, n, suffix, tone=None):
    out = C.convert_probe(img, "latlong", dst, size=n)
    data, applied = tonemap_output(tmp_path / f"w{suffix}", out, tone)
    return P.write_probe(tmp_path / f"whole{suffix}", data, dst, openexr_envmap=True), applied


@pytest.mark.parametrize(("dst", "n", "suffix", "tone"), [
    ("latlong", 24, ".png", None), ("latlong", 32, ".png", None), ("latlong", 16, ".jpg", None),
    ("cross-v", 8, ".png", None), ("faces", 8, ".jpg", None),
    ("faces", 8, ".png", ToneMapping("aces", exposure=-1.5)), ("angular", 20, ".png", ToneMapping("none")),
    ("strip", 6, ".png", ToneMapping("ev")), ("latlong", 16, ".pfm", None), ("cross-h", 8, ".pfm", None),
    ("faces", 4, ".pfm", None),
])  # fmt: skip
def test_streamed_file_is_the_whole_file(tmp_path, monkeypatch, dst, n, suffix, tone):
    monkeypatch.setattr(P, "_CODES_IN_MEMORY", 0)  # spool the codes, as for a large picture
    img = sky(32)
    whole, applied = _whole(tmp_path, img, dst, n, suffix, tone)
    conv = C.convert_probe_bands(img, "latlong", dst, size=n)
    got, streamed = P.stream_probe(tmp_path / f"bands{suffix}", conv, dst, tone=tone, rows=3)
    assert [p.name.replace("bands", "whole") for p in got] == [p.name for p in whole]
    for a, b in zip(whole, got):
        assert a.read_bytes() == b.read_bytes(), b.name
    assert streamed == applied  # the same exposure, log-average and share of pixels at 255
    if suffix != ".pfm":  # released before the encoder ran (a resampling, or the input itself)
        assert getattr(conv, "source", None) is None and getattr(conv, "out", None) is None


@pytest.mark.parametrize("half", [False, True])
def test_streamed_envmap_exr_latlong_is_the_whole_one(tmp_path, half):
    img = sky(32)
    out = C.convert_probe(img, "latlong", "latlong", size=24)
    P.write_probe(tmp_path / "whole.exr", out, "latlong", openexr_envmap=True, **({"half": True} if half else {}))
    P.stream_probe(tmp_path / "bands.exr", C.convert_probe_bands(img, "latlong", "latlong", size=24), "latlong",
                   half=half, rows=2)  # fmt: skip
    (a, ia), (b, ib) = read_exr(tmp_path / "whole.exr"), read_exr(tmp_path / "bands.exr")
    assert np.array_equal(a, b) and ia == ib and ib["envmap"] == "latlong"


def test_metering_grid_is_the_whole_images(tmp_path):
    """Over 2^18 pixels the exposure is metered on every 2nd pixel of every 2nd row: the
    streamed output fetches just those pixels and gets the whole image's exposure."""
    img = np.exp(np.random.default_rng(4).normal(0.0, 1.5, (384, 768, 3))).astype(np.float32)
    whole, applied = _whole(tmp_path, img, "latlong", 384, ".png")
    got, streamed = P.stream_probe(tmp_path / "bands.png", C.convert_probe_bands(img, "latlong", "latlong"),
                                   "latlong", rows=50)  # fmt: skip
    assert streamed == applied and applied.auto
    assert got[0].read_bytes() == whole[0].read_bytes()
    odd = ToneMapping().resolve(img[1::2, 1::2], max_samples=1 << 30)  # another grid meters otherwise
    assert odd.exposure != applied.exposure


@pytest.mark.parametrize(("dst", "n"), [("latlong", 48), ("cube", 32), ("cross-h", 32), ("mirrorball", 72)])
def test_any_subset_of_pixels_has_the_whole_outputs_values(dst, n):
    """Outputs of 4096 pixels or more take OpenCV's taps in :meth:`full`; bands of a row, and a
    few scattered pixels, take the same path per pixel and so the same values, bit for bit."""
    img = sky(64)
    conv = C.convert_probe_bands(img, "latlong", dst, size=n)
    whole = conv.full()
    assert conv.near.size and conv.total >= C._FAST_POINTS  # the refined and OpenCV paths both run
    if dst == "cube":
        got = np.stack([np.concatenate(list(conv.bands(rows=1, face=f))) for f in range(6)])
    else:
        got = np.concatenate(list(conv.bands(rows=1)))
    np.testing.assert_array_equal(got, whole)
    stack = whole.reshape(-1, whole.shape[-2], 3)
    rng = np.random.default_rng(1)
    rows, cols = rng.integers(0, stack.shape[0], 40), rng.integers(0, stack.shape[1], 40)
    np.testing.assert_array_equal(conv.file_pixels(rows, cols), stack[rows, cols])


@pytest.mark.parametrize(("n", "rows", "half"), [(6, 2, False), (7, 3, True), (5, 50, False)])
def test_streamed_envmap_exr_strip_is_the_whole_one(tmp_path, n, rows, half):
    """OpenEXR's cube strip pads each face with its neighbours' nearest texels (fetched first,
    ``file_pixels``) and is resampled band by band: the pixels ``write_probe`` writes of the
    whole strip, the sun's splatted and refined pixels too."""
    img = sky(16)
    opts = {"half": True} if half else {}
    assert P.writes_in_bands(tmp_path / "s.exr", "strip", **opts)
    P.write_probe(tmp_path / "whole.exr", C.convert_probe(img, "latlong", "strip", size=n), "strip",
                  openexr_envmap=True, **opts)  # fmt: skip
    conv = C.convert_probe_bands(img, "latlong", "strip", size=n)
    assert conv.hit.size  # the sun is splatted into the strip
    P.stream_probe(tmp_path / "bands.exr", conv, "strip", half=half, rows=rows)
    (a, ia), (b, ib) = read_exr(tmp_path / "whole.exr"), read_exr(tmp_path / "bands.exr")
    assert a.shape == (6 * n, n, 3) and np.array_equal(a, b) and ia == ib and ib["envmap"] == "cube"


def test_strip_bands_to_imf_takes_bands_across_faces():
    from relightviewer.probe import imf_envmap as imf

    n = 5
    strip = np.random.default_rng(3).random((6 * n, n, 3)).astype(np.float32)
    whole = imf.strip_to_imf(strip)
    y, x = imf.strip_ring_positions(n)
    pieces = np.split(strip, [1, 4, 9, 10, 23])  # bands that straddle the faces' tiles
    np.testing.assert_array_equal(np.concatenate(list(imf.strip_bands_to_imf(pieces, n, strip[y, x]))), whole)
    with pytest.raises(ValueError, match="29 rows"):
        list(imf.strip_bands_to_imf(iter([strip[:29]]), n, strip[y, x]))


def test_streamed_envmap_to_envmap_writes_the_same_file_without_copies(tmp_path):
    from relightviewer.imageio import write_exr
    from relightviewer.tasks.convert import ConvertOptions, run_convert

    write_exr(tmp_path / "in.exr", sky(16), envmap="latlong")
    for stream in (False, True):
        result = run_convert(ConvertOptions(tmp_path / "in.exr", output=tmp_path / f"out{stream}.exr"), stream=stream)
        assert (result.image is None) == stream and result.shape == (16, 32, 3)
    (a, ia), (b, ib), (c, _) = (read_exr(tmp_path / q) for q in ("outFalse.exr", "outTrue.exr", "in.exr"))
    assert np.array_equal(a, b) and np.array_equal(b, c) and ia == ib and ib["envmap"] == "latlong"


@pytest.mark.parametrize("dst", ["latlong", "cross-h"])
def test_the_source_is_freed_before_the_picture_is_encoded(tmp_path, monkeypatch, dst):
    """A 16k lat-long's 1.5 GiB must be gone when Pillow gets the codes (the last band may be a
    view of an unchanged probe and must not keep it)."""
    import gc
    import weakref

    import relightviewer.imageio as imageio

    monkeypatch.setattr(P, "_CODES_IN_MEMORY", 0)
    img = sky(16)
    ref = weakref.ref(img)
    conv = C.convert_probe_bands(img, "latlong", dst, size=16 if dst == "latlong" else None, overwrite_input=True)
    assert dst != "latlong" or conv.out is img
    del img
    alive = []
    real = imageio.write_ldr

    def spy(path, codes, **kw):
        gc.collect()
        alive.append(ref() is not None)
        real(path, codes, **kw)

    monkeypatch.setattr(imageio, "write_ldr", spy)
    P.stream_probe(tmp_path / "o.png", conv, dst, rows=5)
    assert alive == [False]


@pytest.mark.parametrize("src", ["faces", "cross-h"])
def test_a_cube_source_is_padded_in_its_own_buffer(tmp_path, src):
    """Six faces read (or a cube laid out from a cross) sit in a buffer with room for the padded
    copy: a conversion that may overwrite its input pads them there, with the same results."""
    cube = np.random.default_rng(6).random((6, 8, 8, 3)).astype(np.float32)
    cube[1, 2, 3], cube[4, 0, 7] = 5e4, 2e3
    P.write_probe(tmp_path / "c.hdr", cube if src == "faces" else C.cube_to_layout(cube, src), src)
    read, layout = P.read_probe(tmp_path / ("c_px.hdr" if src == "faces" else "c.hdr"), src)
    ref = C.convert_probe(read.copy(), layout, "latlong", size=8, rotation=(5, 10, 0))
    conv = C.convert_probe_bands(read, layout, "latlong", size=8, rotation=(5, 10, 0), overwrite_input=True)
    assert np.shares_memory(conv.source.pad, read) == (src == "faces")
    np.testing.assert_array_equal(conv.full(), ref)
    if src != "faces":  # the cube laid out from the cross was the conversion's own buffer
        assert C._padded_room(C._cube_from_layout(read, src)) is not None


@pytest.mark.parametrize("to,size,half", [("strip", None, False), ("latlong", 12, True), ("strip", 5, False)])
def test_streamed_envmap_to_another_envmap_is_the_whole_one(tmp_path, monkeypatch, to, size, half):
    """A tagged lat-long resampled onto another OpenEXR envmap is written band by band (a 16k
    lat-long to a strip held its input and its output whole) and equals the whole conversion."""
    from relightviewer.imageio import write_exr
    from relightviewer.probe import imf_envmap as imf
    from relightviewer.tasks.convert import ConvertOptions, run_convert

    write_exr(tmp_path / "in.exr", sky(16), envmap="latlong")
    for stream in (False, True):
        if stream:  # the whole-image conversion is not made
            monkeypatch.setattr(imf, "convert_envmap", lambda *a, **k: pytest.fail("made whole"))
        result = run_convert(ConvertOptions(tmp_path / "in.exr", to=to, size=size, half=half,
                                            output=tmp_path / f"out{stream}.exr"), stream=stream)  # fmt: skip
        assert (result.image is None) == stream
    monkeypatch.undo()
    (a, ia), (b, ib) = (read_exr(tmp_path / q) for q in ("outFalse.exr", "outTrue.exr"))
    assert np.array_equal(a, b) and ia == ib and ib["envmap"] == imf.ENVMAP_OF[to]
    whole = imf.convert_envmap(read_exr(tmp_path / "in.exr")[0], "latlong", "cube", 5)
    bands = list(imf.convert_envmap_bands(read_exr(tmp_path / "in.exr")[0], "latlong", "cube", 5, rows=4, chunk=8))
    assert [len(x) for x in bands] == [4] * 7 + [2] and np.array_equal(np.concatenate(bands), whole)
