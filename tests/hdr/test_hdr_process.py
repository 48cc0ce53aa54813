"""What the whole ``hdr merge`` process costs, checked without timing (times are in benchmarks/):
the response's small dense solves run with BLAS on one thread, the command imports no scipy, and
the vectorised RLE encoder of its .hdr output is byte-identical to the per-plane reference."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hdr_helpers import scene
from threadpoolctl import threadpool_info, threadpool_limits

from relightviewer.hdr import debevec1997 as d97
from relightviewer.hdr import merge_exposures, recover_response
from relightviewer.hdr.synthetic import bracket_times, make_stack, write_stack


def _blas_threads() -> list[int]:
    return [m["num_threads"] for m in threadpool_info() if m["user_api"] == "blas"]


@pytest.fixture(scope="module")
def small_stack():
    rad = scene(40, 48)
    return make_stack(rad, bracket_times(rad, 6, 1.0), "s-curve", seed=1)


def test_response_solves_run_single_threaded(small_stack, monkeypatch):
    """Inside every Cholesky solve each BLAS library runs one thread; afterwards the process's own
    thread count is back.  (With BLAS at two threads outside, so that the check can fail.)"""
    seen = []
    original = d97._cholesky_solve

    def spy(S, rhs):
        seen.append(_blas_threads())
        return original(S, rhs)

    monkeypatch.setattr(d97, "_cholesky_solve", spy)
    with threadpool_limits(limits=2, user_api="blas"):
        outside = _blas_threads()
        if not outside or max(outside) < 2:
            pytest.skip(f"BLAS cannot run two threads in this process ({outside})")
        recover_response(small_stack.codes, small_stack.times)
        after = _blas_threads()
    assert len(seen) >= 3  # one solve per channel at least
    assert all(threads and max(threads) == 1 for threads in seen), seen
    assert after == outside


def test_large_code_ranges_keep_the_thread_pool(monkeypatch):
    """Only small systems are limited: above SINGLE_THREAD_MAX_CODES the factorisation may use the pool."""
    calls = []
    monkeypatch.setattr(d97, "single_threaded_blas", lambda: calls.append(1) or d97.contextlib.nullcontext())
    monkeypatch.setattr(d97, "SINGLE_THREAD_MAX_CODES", 64)
    rng = np.random.default_rng(0)
    samples = np.sort(rng.integers(1, 127, (400, 4, 3)), axis=1)
    d97.solve_response_debevec(samples, np.log([1.0, 2.0, 4.0, 8.0]), n_codes=128)
    assert calls == []
    d97.solve_response_debevec(samples // 2, np.log([1.0, 2.0, 4.0, 8.0]), n_codes=64)
    assert calls == [1]


def test_cholesky_solve_matches_numpy():
    rng = np.random.default_rng(2)
    for n in (1, 5, 31, 32, 33, 256):
        A = rng.standard_normal((n, n + 3))
        S = A @ A.T + 1e-3 * np.eye(n)
        b = rng.standard_normal(n)
        np.testing.assert_allclose(d97._cholesky_solve(S, b), np.linalg.solve(S, b), rtol=1e-8, atol=1e-10)
    singular = np.zeros((4, 4))
    singular[0, 0] = 1.0
    np.testing.assert_allclose(d97._cholesky_solve(singular, np.array([2.0, 0, 0, 0])), [2.0, 0, 0, 0])


def test_smoothness_matrix_is_the_second_difference_form():
    n = 12
    v = np.arange(1.0, n - 1)
    L = np.zeros((n - 2, n))
    for r in range(n - 2):
        L[r, r : r + 3] = (1.0, -2.0, 1.0)
    np.testing.assert_array_equal(d97._smoothness_matrix(v, n), L.T @ np.diag(v) @ L)


def test_merge_command_imports_no_scipy(tmp_path, small_stack):
    """``hdr merge`` (recovering the response) loads neither scipy nor OpenCV."""
    paths = write_stack(tmp_path, small_stack)
    code = textwrap.dedent(f"""
        import sys
        from relightviewer.cli import main
        rc = main(["hdr", "merge", *{[str(p) for p in paths]!r}, "--times", {str(tmp_path / "image_list.txt")!r},
                   "-q", "-o", {str(tmp_path / "out.hdr")!r}])
        heavy = sorted(m for m in ("scipy", "cv2", "moderngl") if m in sys.modules)
        print(rc, heavy)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[-2] == "0 []", out.stdout + out.stderr
    assert (tmp_path / "out.hdr").stat().st_size > 0


def test_merge_result_unchanged_by_the_solver_change(small_stack):
    """The numpy Cholesky path gives the curve of SuperLU on the full sparse normal equations."""
    from relightviewer.hdr import as_stack

    stack = as_stack(small_stack.codes, small_stack.times)
    a = merge_exposures(stack)
    b = merge_exposures(stack, solver="spsolve")
    np.testing.assert_allclose(a.response.g, b.response.g, atol=1e-7)
    np.testing.assert_allclose(a.radiance, b.radiance, rtol=1e-5)


@pytest.mark.parametrize("w", [8, 9, 127, 128, 129, 300])
def test_rle_encoder_matches_per_plane_reference(w):
    from relightviewer.imageio import rgbe

    rng = np.random.default_rng(w)
    h = 3
    cases = [
        rng.integers(0, 2, (h, 4, w)),
        rng.integers(0, 256, (h, 4, w)),
        np.zeros((h, 4, w)),
        np.repeat(rng.integers(0, 3, (h, 4, w)), 5, axis=2)[:, :, :w],
        (rng.random((h, 4, w)) < 0.05).cumsum(axis=2),
        np.tile(np.arange(w) // 130, (h, 4, 1)),  # runs longer than 127
    ]
    head = bytes((2, 2, w >> 8, w & 0xFF))
    for planes in cases:
        planes = np.ascontiguousarray(planes.astype(np.uint8))
        ref = bytearray()
        for y in range(h):
            ref += head
            for c in range(4):
                rgbe._rle_plane(planes[y, c], ref)
        assert rgbe._rle_planes(planes, head) == bytes(ref)


def _float_to_rgbe_reference(rgb):
    """The straightforward Radiance ``setcolr`` in float64 (the former implementation)."""
    rgb = np.maximum(np.asarray(rgb, dtype=np.float32), 0.0)
    vmax = rgb.max(axis=-1)
    exp = np.minimum(np.frexp(vmax)[1], 127)
    valid = vmax > 1e-38
    scale = np.where(valid, np.ldexp(256.0, -np.where(valid, exp, 0)), 0.0)
    m = np.clip(np.floor(rgb * scale[..., None] + 0.5), 0, 255).astype(np.uint8)
    out = np.empty(rgb.shape[:-1] + (4,), dtype=np.uint8)
    out[..., :3] = np.where(valid[..., None], m, 0)
    out[..., 3] = np.where(valid, exp + 128, 0).astype(np.uint8)
    return out


def test_float_to_rgbe_matches_the_float64_reference():
    from relightviewer.errors import InputError
    from relightviewer.imageio import rgbe

    rng = np.random.default_rng(5)
    cases = [
        (rng.standard_normal((40, 50, 3)) * np.exp(rng.uniform(-80, 80, (40, 50, 1)))).astype(np.float32),
        np.zeros((3, 4, 3), np.float32),
        np.full((2, 2, 3), 3e38, np.float32),
        np.full((2, 2, 3), 1e-39, np.float32),
        np.array([[[1e-38, 2e-38, 0.0], [0.5, 0.49999997, 255.5], [-1.0, 2.0, -3.0]]], np.float32),
        np.float32(rng.random((7, 3)) * 2.0),  # (N, 3), not an image
    ]
    for rgb in cases:
        np.testing.assert_array_equal(rgbe.float_to_rgbe(rgb), _float_to_rgbe_reference(rgb))
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(InputError, match="NaN or infinite"):
            rgbe.float_to_rgbe(np.array([[[1.0, bad, 0.5]]], np.float32))


def test_sample_ordering_is_lexsort():
    from relightviewer.hdr.sampling import _sort_by

    rng = np.random.default_rng(9)
    for n in (0, 1, 17, 5000):
        score = np.round(rng.random(n) * 20) / 20  # many ties: they keep index order
        a, b = rng.integers(0, 64, n), rng.integers(0, 144, n)
        np.testing.assert_array_equal(_sort_by(score, a * 144 + b), np.lexsort((score, b, a)))
