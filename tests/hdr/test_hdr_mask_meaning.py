"""One meaning of ``--mask`` everywhere: white = use, black = ignore; ``--invert-mask`` swaps (#17 item 7)."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.imageio import write_image
from relightviewer.intrinsic.sequence import load_mask
from relightviewer.tasks.merge import BracketOptions, read_bracket


def _bracket(tmp_path, h=24, w=32):
    rng = np.random.default_rng(0)
    radiance = 0.05 + rng.random((h, w, 3)).astype(np.float32)
    paths = []
    for k, t in enumerate((1 / 8, 1 / 2, 2.0)):
        p = tmp_path / f"e{k}.png"
        write_image(p, np.clip(radiance * t, 0, 1) ** (1 / 2.2))
        paths.append(p)
    return paths, (1 / 8, 1 / 2, 2.0)


def test_hdr_mask_white_is_used_like_reflectance(tmp_path):
    paths, times = _bracket(tmp_path)
    m = np.zeros((24, 32, 3), np.float32)
    m[:, :10] = 1.0  # white: use these columns
    m[0, 20] = (0.9, 0.0, 0.0)  # a red pixel: mean 0.3, black for both readers
    write_image(tmp_path / "mask.png", m)
    _, excluded = read_bracket(BracketOptions(tuple(paths), times=times, mask=tmp_path / "mask.png"))
    use = load_mask(tmp_path / "mask.png", (24, 32))
    assert excluded.shape == (24, 32) and np.array_equal(~excluded, use)
    assert not excluded[:, :10].any() and excluded[:, 10:].all()
    _, inverted = read_bracket(BracketOptions(tuple(paths), times=times, mask=tmp_path / "mask.png", invert_mask=True))
    assert np.array_equal(inverted, ~excluded)
    assert np.array_equal(~inverted, load_mask(tmp_path / "mask.png", (24, 32), invert=True))


def test_hdr_mask_that_leaves_nothing_is_refused(tmp_path, capsys):
    from relightviewer.cli import main

    paths, times = _bracket(tmp_path)
    write_image(tmp_path / "black.png", np.zeros((24, 32, 3), np.float32))
    with pytest.raises(InputError, match="no pixel to sample"):
        read_bracket(BracketOptions(tuple(paths), times=times, mask=tmp_path / "black.png"))
    (tmp_path / "times.txt").write_text("".join(f"{p.name} {t}\n" for p, t in zip(paths, times)))
    out = tmp_path / "r.hdr"
    assert main(["hdr", "merge", *map(str, paths), "--times", str(tmp_path / "times.txt"), "--mask",
                 str(tmp_path / "black.png"), "--invert-mask", "-o", str(out), "-q"]) == 0
    assert out.exists()
