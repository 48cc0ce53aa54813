"""The start-up costs taken out of ``hdr merge`` keep their results: the radix argsort of the sample
selection is numpy's stable argsort, the bracket spacing is np.unique's, the BLAS limit reuses one
threadpoolctl controller until something is imported, and the threaded merge is the serial one."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from relightviewer.hdr import debevec1997 as d97
from relightviewer.hdr.sampling import _stable_argsort


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int64, np.uint16, np.uint32, np.int32])
def test_stable_argsort_is_numpys(dtype):
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 17, 5000):
        if np.dtype(dtype).kind == "f":
            cases = [np.round(rng.random(n) * 30) / 7, rng.random(n) * 1e30, rng.standard_normal(n)]
        else:
            top = min(np.iinfo(dtype).max, 2**40)
            cases = [rng.integers(0, 50, n), rng.integers(0, top, n, dtype=np.int64),
                     rng.integers(np.iinfo(dtype).min // 2 if np.iinfo(dtype).min else 0, 50, n)]
        for v in cases:
            v = v.astype(dtype)
            np.testing.assert_array_equal(_stable_argsort(v), np.argsort(v, kind="stable"))


def test_stable_argsort_signed_zero_and_nan():
    v = np.array([0.5, -0.0, 0.0, 2.0, -0.0, 0.5], np.float32)
    np.testing.assert_array_equal(_stable_argsort(v), np.argsort(v, kind="stable"))
    v = np.array([1.0, np.nan, 0.0, 3.0], np.float32)
    np.testing.assert_array_equal(_stable_argsort(v), np.argsort(v, kind="stable"))


def test_bracket_spacing_matches_unique():
    rng = np.random.default_rng(4)

    def reference(lt):
        u = np.unique(np.round(np.asarray(lt, dtype=np.float64).reshape(-1), 9))
        return float(np.mean(np.diff(u))) / np.log(2.0) if u.size > 1 else 1.0

    cases = [np.log([1.0]), np.log([2.0, 2.0]), np.log([1 / 8000, 30.0]), np.log([4.0, 1.0, 16.0, 1.0, 4.0]),
             np.log(2.0) * rng.integers(-10, 10, 12) + 1e-11 * rng.standard_normal(12),
             np.log(rng.random(9))]
    for lt in cases:
        assert d97.bracket_spacing(lt) == reference(lt)


def test_blas_limit_keeps_its_controller_until_an_import(monkeypatch):
    with d97.single_threaded_blas():
        pass
    from relightviewer import cores

    first = cores._blas_controller()
    with d97.single_threaded_blas():  # the HDR solve's name for relightviewer.cores.single_threaded_blas
        pass
    assert cores._blas_controller() is first
    monkeypatch.setitem(sys.modules, "h5_pretend_new_extension", sys)  # something was imported
    assert cores._blas_controller() is not first


def _random_tables(rng, P, n=256):
    num = rng.uniform(-1.0, 1.0, (P, n, 3)).astype(np.float32)
    den = rng.uniform(0.1, 1.0, (P, n, 3)).astype(np.float32)
    den[:, :3] = 0.0  # black codes carry no weight
    den[:, -3:] = 0.0  # nor do white ones: the fallback tables are used
    return num, den, rng.standard_normal((n, 3)), rng.standard_normal((n, 3))


@pytest.mark.parametrize("deghost", [None, 0.5])
@pytest.mark.parametrize("log_domain", [True, False])
def test_threaded_merge_is_the_serial_merge(monkeypatch, deghost, log_domain):
    """Two threads (a core idle) and one give the same bytes and counts, for every chunking."""
    from relightviewer.hdr import merge

    rng = np.random.default_rng(7)
    P, H, W = 4, 37, 29
    codes = [rng.integers(0, 256, (H, W, 3)).astype(np.uint8) for _ in range(P)]
    for c in codes:
        c[3:9, 2:7] = 255  # clipped white in every exposure
        c[20:30, 10:12, 1] = 0  # black in every exposure (one channel)
    num, den, fs, fl = _random_tables(rng, P)
    times = np.array([1.0, 4.0, 0.25, 2.0])
    results = {}
    for idle in (0, 1):
        monkeypatch.setattr(merge, "_idle_cores", lambda idle=idle: idle)
        for chunk in (1, 29 * 5, 29 * 18, 1 << 14):
            seen = []
            out, counts = merge.lut_merge(codes, num, den, fs, fl, times, log_domain, 255, chunk,
                                          progress=lambda f, m, seen=seen: seen.append(f), deghost=deghost)
            assert seen == sorted(seen) and seen[-1] == 1.0
            results[idle, chunk] = (out.tobytes(), vars(counts))
    reference = results[0, 1 << 14]
    assert reference[1]["saturated"] > 0 and reference[1]["black"] > 0
    assert all(r == reference for r in results.values())


def test_threaded_merge_cancels_and_raises(monkeypatch):
    from relightviewer.errors import CancelledError
    from relightviewer.hdr import merge

    monkeypatch.setattr(merge, "_idle_cores", lambda: 1)
    rng = np.random.default_rng(8)
    codes = [rng.integers(0, 256, (64, 16, 3)).astype(np.uint8) for _ in range(3)]
    num, den, fs, fl = _random_tables(rng, 3)

    def cancel(fraction, message):
        raise CancelledError("cancelled")

    with pytest.raises(CancelledError):
        merge.lut_merge(codes, num, den, fs, fl, np.array([1.0, 2.0, 4.0]), True, 255, 16, progress=cancel)
    # an exposure shorter than the others: only the worker's rows (32..63) fail, and its error is raised
    bad = codes[:2] + [codes[2][:40]]
    with pytest.raises(ValueError):
        merge.lut_merge(bad, num, den, fs, fl, np.array([1.0, 2.0, 4.0]), True, 255, 16)
    monkeypatch.setattr(merge, "_idle_cores", lambda: 0)
    with pytest.raises(ValueError):  # as on one thread
        merge.lut_merge(bad, num, den, fs, fl, np.array([1.0, 2.0, 4.0]), True, 255, 16)


def test_merge_command_writes_the_same_file_on_one_or_two_threads(tmp_path, monkeypatch):
    """``hdr merge`` of a small synthetic stack (5 chunks of rows): the .hdr bytes do not depend on
    whether a second thread merged."""
    from hdr_helpers import scene

    from relightviewer.cli import main
    from relightviewer.hdr import merge
    from relightviewer.hdr.synthetic import bracket_times, make_stack, write_stack

    rad = scene(40, 48)
    paths = write_stack(tmp_path, make_stack(rad, bracket_times(rad, 5, 1.5), "s-curve", seed=2))
    import threading

    import relightviewer.hdr as hdr

    lut_merge, chunk = hdr.lut_merge, merge._merge_chunk
    monkeypatch.setattr(hdr, "lut_merge", lambda *a, **k: lut_merge(*a[:8], 48 * 8, *a[9:], **k))
    threads = set()
    monkeypatch.setattr(merge, "_merge_chunk", lambda *a: threads.add(threading.current_thread().name) or chunk(*a))
    files = []
    for idle in (0, 1):
        monkeypatch.setattr(merge, "_idle_cores", lambda idle=idle: idle)
        out = tmp_path / f"out{idle}.hdr"
        assert main(["hdr", "merge", *map(str, paths), "--times", str(tmp_path / "image_list.txt"), "-q",
                     "-o", str(out)]) == 0
        files.append(out.read_bytes())
    assert len(files[0]) > 1000 and files[0] == files[1]
    assert "hdr-merge" in threads  # the second thread did merge rows
