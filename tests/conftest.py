"""Shared fixtures: the real captures in ../shared/data (skipped when absent)."""

from __future__ import annotations

import os

# One BLAS thread per test process: pytest-xdist already runs one process per core, and a
# multi-threaded OpenBLAS on a loaded 2-core box stalls small solves for up to a second.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

# The occlusion precompute's disk cache: one fresh folder per test run, shared by the xdist workers
# and the viewer/CLI subprocesses (they inherit the variable), never the user's ~/.cache.
if "RELIGHTVIEWER_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["RELIGHTVIEWER_CACHE_DIR"] = tempfile.mkdtemp(prefix="relightviewer-test-cache-")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Folder of real test captures; the test is skipped when it is not there (a fresh clone)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real test data not found at {SHARED_DATA} (only present beside the project checkout)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def probe_files(shared_data) -> list[Path]:
    files = sorted((shared_data / "probes").glob("*.hdr"))
    if not files:
        pytest.skip("no probes in shared data")
    return files
