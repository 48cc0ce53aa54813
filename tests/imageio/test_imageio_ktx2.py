"""KTX 2.0 mip-mapped cubes (``imageio/ktx2.py``, ``probe glossy -o X.ktx2``; #17 item 3).

The layout is checked field by field against the KTX 2.0 specification with ``struct`` (not with
the module's own reader), the pixels through the reader; libktx (``pyktx``) validates the file
independently where it is installed.
"""

from __future__ import annotations

import re
import struct

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.errors import FormatError, InputError
from relightviewer.imageio import read_image, write_image
from relightviewer.imageio.ktx2 import ktx2_cube_bytes, read_ktx2_cube, write_ktx2_cube


def _chain(n: int, count: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.random((6, n >> p, n >> p, 3)).astype(np.float32) * 10 for p in range(count)]


@pytest.mark.parametrize("fmt, vk, channel", [("rgba16f", 97, 2), ("rgba32f", 109, 4)])
def test_layout_follows_the_specification(tmp_path, fmt, vk, channel):
    levels = _chain(16, 3)
    blob, clamped = ktx2_cube_bytes(levels, fmt, {"relightviewer.roughness": "0,0.5,1"})
    assert clamped == 0
    ident, vk_format, type_size, w, h, depth, layers, faces, count, scheme = struct.unpack_from("<12s9I", blob)
    assert ident == b"\xabKTX 20\xbb\r\n\x1a\n"
    assert (vk_format, type_size, w, h, depth, layers, faces, count, scheme) == (vk, channel, 16, 16, 0, 0, 6, 3, 0)
    dfd_off, dfd_len, kvd_off, kvd_len, sgd_off, sgd_len = struct.unpack_from("<4I2Q", blob, 48)
    assert dfd_off == 80 + 24 * 3 and kvd_off == dfd_off + dfd_len and (sgd_off, sgd_len) == (0, 0)
    # Basic Data Format Descriptor: RGBSDA, BT.709, linear, 1x1 texels, four signed float samples
    total, word0, word1 = struct.unpack_from("<3I", blob, dfd_off)
    assert total == dfd_len == 4 + 24 + 4 * 16 and word0 == 0 and word1 == 2 | (24 + 64) << 16
    model, primaries, transfer, flags = blob[dfd_off + 12:dfd_off + 16]
    assert (model, primaries, transfer, flags) == (1, 1, 1, 0)
    assert blob[dfd_off + 16:dfd_off + 20] == b"\0\0\0\0" and blob[dfd_off + 20] == 4 * channel
    for i, channel_id in enumerate((0, 1, 2, 15)):
        word, position, lower, upper = struct.unpack_from("<I I f f", blob, dfd_off + 28 + 16 * i)
        assert word & 0xFFFF == 8 * channel * i and (word >> 16) & 0xFF == 8 * channel - 1
        assert word >> 24 == channel_id | 0xC0 and position == 0 and (lower, upper) == (-1.0, 1.0)
    # key/value data: sorted keys, 4-byte padding, NUL-terminated values
    pos, keys = kvd_off, []
    while pos < kvd_off + kvd_len:
        (n,) = struct.unpack_from("<I", blob, pos)
        key, value = blob[pos + 4:pos + 4 + n].split(b"\0")[:2]
        keys.append(key)
        pos += 4 + n + (-n % 4)
        assert blob[pos - (-n % 4) - 1] == 0
    assert keys == sorted(keys) and b"KTXwriter" in keys and pos == kvd_off + kvd_len
    # level index: level 0 the largest; data stored smallest first, each level aligned to lcm(texel, 4)
    entries = [struct.unpack_from("<3Q", blob, 80 + 24 * p) for p in range(3)]
    align = int(np.lcm(4 * channel, 4))
    for p, (offset, length, raw) in enumerate(entries):
        assert length == raw == 6 * (16 >> p) ** 2 * 4 * channel and offset % align == 0
    assert entries[2][0] >= kvd_off + kvd_len and entries[2][0] - (kvd_off + kvd_len) < align
    assert entries[2][0] < entries[1][0] < entries[0][0] and entries[0][0] + entries[0][1] == len(blob)
    path = tmp_path / f"c_{fmt}.ktx2"
    write_ktx2_cube(path, levels, fmt, {"relightviewer.roughness": "0,0.5,1"})
    cube = read_ktx2_cube(path)
    assert cube.vk_format == vk and cube.metadata["relightviewer.roughness"] == "0,0.5,1"
    for mine, back in zip(levels, cube.levels):
        np.testing.assert_allclose(back[..., :3], mine, rtol=1e-3 if channel == 2 else 0)
        assert np.all(back[..., 3] == 1.0)


def test_half_floats_clamp_a_sun_and_nan_is_refused(tmp_path):
    levels = _chain(4, 1)
    levels[0][2, 1, 1] = 2e5
    blob, clamped = ktx2_cube_bytes(levels)
    assert clamped == 1
    path = tmp_path / "sun.ktx2"
    path.write_bytes(blob)
    assert read_ktx2_cube(path).levels[0][2, 1, 1, 0] == 65504.0
    assert ktx2_cube_bytes(levels, "rgba32f")[1] == 0
    levels[0][0, 0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        write_ktx2_cube(tmp_path / "nan.ktx2", levels)
    assert not (tmp_path / "nan.ktx2").exists()


@pytest.mark.parametrize("sizes, match", [((12, 6), "power of two"), ((4, 2, 1, 1), "too small|level 3"),
                                          ((8, 8), "level 1 must be 4")])
def test_bad_chains_are_refused(sizes, match):
    with pytest.raises(InputError, match=match):
        ktx2_cube_bytes([np.zeros((6, n, n, 3), np.float32) for n in sizes])


def test_reader_refuses_other_files(tmp_path):
    bad = tmp_path / "x.ktx2"
    bad.write_bytes(b"\xabKTX 11\xbb\r\n\x1a\n" + bytes(80))
    with pytest.raises(FormatError, match="x.ktx2"):
        read_ktx2_cube(bad)
    blob = bytearray(ktx2_cube_bytes(_chain(4, 2))[0])
    blob[80:88] = struct.pack("<Q", 3)  # level 0 at an unaligned offset
    bad.write_bytes(bytes(blob))
    with pytest.raises(FormatError, match="level 0"):
        read_ktx2_cube(bad)


@pytest.fixture(scope="module")
def sky(tmp_path_factory):
    d = tmp_path_factory.mktemp("ktx")
    h = 16
    v = (np.arange(h) + 0.5) / h
    probe = np.broadcast_to(np.where(v < 0.5, 2.0 - 2 * v, 0.1)[:, None, None], (h, 2 * h, 3)).astype(np.float32)
    probe = probe.copy()
    probe[3, 20] = 1e5
    write_image(d / "sky.pfm", probe)
    return d, probe


def test_glossy_writes_one_mip_level_per_roughness(sky, capsys):
    from relightviewer.diffuse.glossy import prefilter_glossy
    from relightviewer.probe.convert import convert_probe

    d, probe = sky
    out = d / "spec.ktx2"
    assert main(["probe", "glossy", str(d / "sky.pfm"), "--roughness", "0.5,1", "--size", "8", "-o", str(out),
                 "--ktx-format", "rgba32f"]) == 0  # fmt: skip
    said = capsys.readouterr().out
    assert "3 mip levels" in said and "0: 8² r0, 1: 4² r0.5, 2: 2² r1" in said
    cube = read_ktx2_cube(out)
    assert [lv.shape for lv in cube.levels] == [(6, 8, 8, 4), (6, 4, 4, 4), (6, 2, 2, 4)]
    assert cube.metadata["relightviewer.roughness"] == "0,0.5,1" and cube.metadata["relightviewer.lobe"] == "ggx"
    np.testing.assert_allclose(cube.levels[0][..., :3], convert_probe(probe, "latlong", "cube", size=8), rtol=1e-6)
    for k, r in ((1, 0.5), (2, 1.0)):
        want = prefilter_glossy(probe, [r], layout="cube", size=8 >> k)[0].map
        np.testing.assert_allclose(cube.levels[k][..., :3], want, rtol=1e-6)
    assert read_image(d / "sky.pfm").shape == probe.shape  # the input untouched


@pytest.mark.parametrize("extra, match", [(["--size", "12"], "power of two"), (["--size", "2"], "too small"),
                                          (["--roughness", "1,0.5"], "must increase"),
                                          (["--to", "cross-h"], "cube map")])
def test_glossy_ktx2_user_errors_are_one_line(sky, capsys, extra, match):
    d, _ = sky
    out = d / "bad.ktx2"
    assert main(["probe", "glossy", str(d / "sky.pfm"), "-o", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0] and re.search(match, err[0]), err
    assert not out.exists()


def test_libktx_reads_the_file(sky, tmp_path):
    pyktx = pytest.importorskip("pyktx", reason="pyktx (libktx's Python binding) is not installed: PyPI has only "
                                "its source, which needs libktx built and installed first")
    levels = _chain(8, 4)
    path = tmp_path / "c.ktx2"
    write_ktx2_cube(path, levels)
    tex = pyktx.KtxTexture2.create_from_named_file(str(path), pyktx.KtxTextureCreateFlagBits.LOAD_IMAGE_DATA_BIT)
    assert (tex.num_levels, tex.num_faces, tex.base_width, tex.base_height) == (4, 6, 8, 8)
    assert tex.vk_format == pyktx.VkFormat.VK_FORMAT_R16G16B16A16_SFLOAT
    assert tex.image_size(0) == 8 * 8 * 8  # one face of level 0: 8x8 texels of 8 bytes
