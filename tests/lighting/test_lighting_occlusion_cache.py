"""The one atomic .npz cache write that the occlusion and lighting disk caches share."""

from __future__ import annotations

import numpy as np

from relightviewer.lighting.memo import write_npz_atomically


def test_a_cache_file_is_written_whole_or_not_at_all(tmp_path):
    path = tmp_path / "made" / "here.npz"
    assert write_npz_atomically(path, {"a": np.arange(5), "s": np.array("text")}, ".test-")
    with np.load(path, allow_pickle=False) as z:
        assert z["a"].tolist() == [0, 1, 2, 3, 4] and str(z["s"]) == "text"
    assert sorted(p.name for p in path.parent.iterdir()) == ["here.npz"]  # no temporary file left
    # the target is a folder: the replace fails, the temporary file is removed, nothing raised
    taken = tmp_path / "taken.npz"
    taken.mkdir()
    assert not write_npz_atomically(taken, {"a": np.arange(3)}, ".test-")
    assert taken.is_dir() and sorted(p.name for p in tmp_path.iterdir()) == ["made", "taken.npz"]
    # the folder cannot be made (a file is in the way)
    (tmp_path / "file").write_text("x")
    assert not write_npz_atomically(tmp_path / "file" / "x.npz", {"a": np.arange(3)}, ".test-")
