"""The lighting memo: results remembered by content, read-only, within a byte budget."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from relightviewer.lighting import memo as memo_module
from relightviewer.lighting.memo import ContentMemo


def _counting(result):
    calls = {"n": 0}

    def compute():
        calls["n"] += 1
        return result()

    return calls, compute


def test_same_content_is_computed_once_and_a_changed_pixel_again():
    m = ContentMemo()
    a = np.arange(12, dtype=np.float32).reshape(2, 2, 3)
    calls, compute = _counting(lambda: a * 2)
    first = m.get_or_compute("double", [a], ("x",), compute)
    again = m.get_or_compute("double", [a.copy()], ("x",), compute)  # equal bytes, another array
    assert calls["n"] == 1 and again is first and m.hits == 1
    b = a.copy()
    b[1, 1, 2] += 1e-6
    m.get_or_compute("double", [b], ("x",), compute)
    m.get_or_compute("double", [a], ("y",), compute)  # other options
    m.get_or_compute("triple", [a], ("x",), compute)  # another computation
    m.get_or_compute("double", [a.astype(np.float64)], ("x",), compute)  # same values, other dtype
    m.get_or_compute("double", [a.reshape(4, 3)], ("x",), compute)  # same bytes, other shape
    assert calls["n"] == 6 and m.misses == 6


def test_results_are_read_only_so_no_caller_changes_another_ones():
    m = ContentMemo()
    a = np.ones((4, 4), np.float32)
    cube, sh, none = m.get_or_compute("f", [a], (), lambda: (a + 1, np.zeros(3), None))
    assert none is None
    with pytest.raises(ValueError, match="read-only"):
        cube[0, 0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        sh[0] = 1.0


def test_budget_drops_the_least_recently_used_and_never_keeps_a_large_result():
    item = np.zeros(1000, np.float32)  # 4000 bytes
    m = ContentMemo(max_bytes=4 * 4000)  # keeps 4 such results; one may take a quarter
    keys = [np.full(2, k, np.float32) for k in range(5)]
    for k in keys[:4]:
        m.get_or_compute("f", [k], (), lambda: item.copy())
    m.get_or_compute("f", [keys[0]], (), lambda: pytest.fail("should be remembered"))  # 0 is now recent
    m.get_or_compute("f", [keys[4]], (), lambda: item.copy())  # drops 1, the least recently used
    assert len(m) == 4 and m.nbytes <= m.max_bytes
    calls, compute = _counting(lambda: item.copy())
    m.get_or_compute("f", [keys[1]], (), compute)
    assert calls["n"] == 1
    big = np.zeros(4000, np.float32)  # 16000 bytes > a quarter of the budget
    calls, compute = _counting(lambda: big.copy())
    m.get_or_compute("f", [keys[2]], ("big",), compute)
    m.get_or_compute("f", [keys[2]], ("big",), compute)
    assert calls["n"] == 2


def test_large_inputs_are_not_hashed(monkeypatch):
    monkeypatch.setattr(memo_module, "MAX_INPUT_BYTES", 100)
    m = ContentMemo()
    a = np.zeros(64, np.float32)  # 256 bytes
    assert ContentMemo.key("f", [a], ()) is None
    calls, compute = _counting(lambda: a + 1)
    m.get_or_compute("f", [a], (), compute)
    m.get_or_compute("f", [a], (), compute)
    assert calls["n"] == 2 and len(m) == 0


def test_threads_get_the_same_values():
    m = ContentMemo()
    a = np.random.default_rng(0).random((8, 16, 3)).astype(np.float32)
    out = []

    def work():
        out.append(m.get_or_compute("sum", [a], (), lambda: a.sum(axis=0)))

    threads = [threading.Thread(target=work) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 6 and all(np.array_equal(o, a.sum(axis=0)) for o in out)


def test_the_session_prepares_a_probe_it_has_met_from_memory():
    from relightviewer.lighting.memo import LIGHTING_MEMO
    from relightviewer.lighting.session import LightingSession

    probe = np.full((64, 128, 3), 0.25, np.float32)
    probe[20, 40] = 5.0e4  # a sun, so the split and both diffuse cubes are computed
    first = LightingSession()
    first.set_probe("p", probe)
    light_a = first.resolve()
    hits = LIGHTING_MEMO.hits
    second = LightingSession()
    second.set_probe("p", probe.copy())
    light_b = second.resolve()
    assert LIGHTING_MEMO.hits >= hits + 3  # the cube, its diffuse, the sun split (and the remainder's)
    np.testing.assert_array_equal(light_a.environment.cube, light_b.environment.cube)
    np.testing.assert_array_equal(light_a.irradiance_sh, light_b.irradiance_sh)
    assert light_a.sun is not None and np.allclose(light_a.sun.direction, light_b.sun.direction)


def test_disk_keeps_results_between_runs_and_reads_no_foreign_file(tmp_path, monkeypatch):
    from relightviewer.diffuse.sun import SunInfo

    monkeypatch.setenv("RELIGHTVIEWER_CACHE_DIR", str(tmp_path))
    a = np.linspace(0, 1, 48, dtype=np.float32).reshape(4, 4, 3)
    sun = SunInfo(np.array([0.0, 1.0, 0.0]), 1e-4, np.ones(3), np.full(3, 2.0), 0.01, 9.0, 3, np.zeros(3), 0.4)
    calls, compute = _counting(lambda: (a * 2, None, 0.25, sun))
    first = ContentMemo().get_or_compute("f", [a], (1,), compute, disk=True)
    again = ContentMemo().get_or_compute("f", [a], (1,), compute, disk=True)  # a new process, in effect
    assert calls["n"] == 1
    np.testing.assert_array_equal(again[0], first[0])
    assert again[1] is None and again[2] == 0.25 and isinstance(again[3], SunInfo)
    np.testing.assert_array_equal(again[3].irradiance, sun.irradiance)
    assert again[3].pixels == 3 and again[3].power_fraction == 0.4
    files = list((tmp_path / "lighting").glob("v*.npz"))
    assert len(files) == 1
    files[0].write_bytes(b"not an npz")  # damaged: computed again, and replaced
    ContentMemo().get_or_compute("f", [a], (1,), compute, disk=True)
    assert calls["n"] == 2
    monkeypatch.setattr(memo_module, "_FINGERPRINT", ["other code"])  # an edited package
    ContentMemo().get_or_compute("f", [a], (1,), compute, disk=True)
    assert calls["n"] == 3 and len(list((tmp_path / "lighting").glob("v*.npz"))) == 2


def test_disk_cache_is_trimmed_to_its_budget_and_can_be_off(tmp_path, monkeypatch):
    monkeypatch.setenv("RELIGHTVIEWER_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(memo_module, "DISK_BUDGET", 3 * 4000 + 2000)  # three 4000-byte results and their headers
    for k in range(5):
        ContentMemo().get_or_compute("f", [np.full(2, k, np.float32)], (), lambda: np.zeros(1000, np.float32),
                                     disk=True)  # fmt: skip
    sizes = [p.stat().st_size for p in (tmp_path / "lighting").glob("v*.npz")]
    assert 1 <= len(sizes) <= 3 and sum(sizes) <= memo_module.DISK_BUDGET
    monkeypatch.setenv("RELIGHTVIEWER_CACHE_DIR", "off")
    calls, compute = _counting(lambda: np.ones(3))
    ContentMemo().get_or_compute("g", [np.ones(2)], (), compute, disk=True)
    ContentMemo().get_or_compute("g", [np.ones(2)], (), compute, disk=True)
    assert calls["n"] == 2
