"""Loading photo sequences: per-sample validity from LDR codes, masks, 16-bit files, errors."""

import numpy as np
import pytest

from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.imageio import write_image
from relightviewer.intrinsic import estimate_reflectance, load_sequence


def _write_stack(folder, codes, suffix=".png"):
    paths = []
    for t, c in enumerate(codes):
        p = folder / f"im{t}{suffix}"
        write_image(p, c)
        paths.append(p)
    return paths


def test_clipped_and_black_codes_are_excluded_per_channel(tmp_path):
    rng = np.random.default_rng(0)
    codes = rng.integers(20, 200, (4, 12, 16, 3)).astype(np.uint8)
    codes[1, 2:5, 3:6, 0] = 255  # clipped red
    codes[2, 7, 8, :] = 0  # black
    seq = load_sequence(_write_stack(tmp_path, codes))
    assert seq.kind == "ldr" and len(seq.images) == 4
    assert seq.mask.shape == (4, 12, 16, 3)
    assert not seq.mask[1, 2:5, 3:6, 0].any() and seq.mask[1, 2:5, 3:6, 1:].all()
    assert not seq.mask[2, 7, 8].any()
    assert seq.mask.sum() == seq.mask.size - 9 - 3
    np.testing.assert_allclose(seq.images[0], codes[0] / 255.0, atol=1e-7)
    res = estimate_reflectance(seq.images, seq.mask)
    assert np.all(np.isfinite(res.reflectance))


def test_sixteen_bit_and_srgb(tmp_path):
    codes = np.full((3, 6, 8, 3), 30000, np.uint16)
    codes[0, 0, 0, 2] = 65535
    codes[1] = 40000
    seq = load_sequence(_write_stack(tmp_path, codes), linearize="srgb")
    assert not seq.mask[0, 0, 0, 2] and seq.mask.sum() == seq.mask.size - 1
    v = 30000 / 65535
    assert np.isclose(seq.images[2][0, 0, 0], ((v + 0.055) / 1.055) ** 2.4, rtol=1e-5)


def test_masks(tmp_path):
    codes = np.full((3, 6, 8, 3), 100, np.uint8)
    paths = _write_stack(tmp_path, codes)
    m = np.zeros((6, 8), bool)
    m[:, :4] = True
    assert np.array_equal(load_sequence(paths, mask=m).mask, m)
    assert np.array_equal(load_sequence(paths, mask=m, invert_mask=True).mask, ~m)
    write_image(tmp_path / "mask.png", np.repeat(m[..., None], 3, axis=2).astype(np.float32))
    assert np.array_equal(load_sequence(paths, mask=tmp_path / "mask.png").mask, m)
    write_image(tmp_path / "black.png", np.zeros((6, 8, 3), np.float32))
    with pytest.raises(InputError, match="excludes every pixel"):
        load_sequence(paths, mask=tmp_path / "black.png")
    with pytest.raises(ShapeMismatchError):
        load_sequence(paths, mask=np.ones((5, 8), bool))


def test_errors(tmp_path):
    codes = np.full((2, 6, 8, 3), 100, np.uint8)
    paths = _write_stack(tmp_path, codes)
    with pytest.raises(InputError, match="at least 2"):
        load_sequence(paths[:1])
    write_image(tmp_path / "big.png", np.full((7, 8, 3), 100, np.uint8))
    with pytest.raises(ShapeMismatchError, match="big.png"):
        load_sequence([*paths, tmp_path / "big.png"])
    write_image(tmp_path / "h.exr", np.ones((6, 8, 3), np.float32))
    with pytest.raises(InputError, match="do not mix"):
        load_sequence([*paths, tmp_path / "h.exr"])
    with pytest.raises(InputError, match="LDR photos only"):
        load_sequence([tmp_path / "h.exr", tmp_path / "h.exr"], linearize="srgb")
    with pytest.raises(InputError):
        load_sequence(paths, min_code=200, max_code=100)
    with pytest.raises(InputError, match="no such"):
        load_sequence([tmp_path / "nope.png", paths[0]])
