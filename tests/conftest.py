"""Shared fixtures: the real captures in ../shared/data (skipped when absent)."""

from __future__ import annotations

import os
import sys

# Keep the compiled, assertion-rewritten test modules between runs even where the environment sets
# PYTHONDONTWRITEBYTECODE (as these machines do): rewriting ~200 test modules costs each xdist worker
# 4-6 s per run. Subprocesses (the CLI and viewer under test) inherit the same choice.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

# One BLAS thread per test process: pytest-xdist already runs one process per core, and a
# multi-threaded OpenBLAS on a loaded 2-core box stalls small solves for up to a second.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

# The occlusion precompute's disk cache: one fresh folder per test run, shared by the xdist workers
# and the viewer/CLI subprocesses (they inherit the variable), never the user's ~/.cache.
if "RELIGHTVIEWER_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["RELIGHTVIEWER_CACHE_DIR"] = tempfile.mkdtemp(prefix="relightviewer-test-cache-")
# The refined occlusion (issue 12) costs each fresh cache folder seconds per mesh, in every viewer
# and render subprocess: the suite runs the coarse one unless a test asks for the refinement
# (tests/gui/test_gui_occlusion.py, tests/render/test_render_occlusion.py, tests/lighting/).
os.environ.setdefault("RELIGHTVIEWER_OCCLUSION_LEVELS", "0")
# The viewer's remembered settings (gui/settings.py) likewise: never the user's config folder.
if "RELIGHTVIEWER_CONFIG_DIR" not in os.environ:
    import tempfile

    os.environ["RELIGHTVIEWER_CONFIG_DIR"] = tempfile.mkdtemp(prefix="relightviewer-test-config-")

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


# Measured seconds per test file (tests/file_durations.json, refreshed with
# `pytest -n 2 --update-file-durations`); a file not in it is estimated from its marks.
FILE_DURATIONS = Path(__file__).with_name("file_durations.json")
_MARK_COST = {"window": 8.0, "slow": 3.0, "gl": 0.6}


def pytest_addoption(parser):
    parser.addoption("--update-file-durations", action="store_true",
                     help="write the measured seconds per test file to tests/file_durations.json (orders the files)")


def _file_of(nodeid: str) -> str:
    return nodeid.split("::")[0]


def pytest_collection_modifyitems(session, config, items):
    """Run the costly files first so ``-n 2 --dist loadfile`` ends with many small files on both workers.

    xdist hands out whole files in collection order; a 30 s file handed out last leaves the other
    worker idle for its length. Files are ordered by their measured (or mark-estimated) seconds,
    stably, so the tests within a file keep their order (module fixtures rely on it).
    """
    import json

    measured = json.loads(FILE_DURATIONS.read_text()) if FILE_DURATIONS.is_file() else {}
    estimate: dict[str, float] = {}
    for item in items:
        marks = {m.name for m in item.iter_markers()}
        each = sum(c for name, c in _MARK_COST.items() if name in marks) or 0.05
        estimate[_file_of(item.nodeid)] = estimate.get(_file_of(item.nodeid), 0.0) + each
    cost = {f: float(measured.get(f, e)) for f, e in estimate.items()}
    items.sort(key=lambda item: -cost[_file_of(item.nodeid)])


_measured_seconds: dict[str, float] = {}


def pytest_runtest_logreport(report):
    _measured_seconds[_file_of(report.nodeid)] = _measured_seconds.get(_file_of(report.nodeid), 0.0) + report.duration


def pytest_sessionfinish(session, exitstatus):
    """With --update-file-durations, the controller (not an xdist worker) writes the per-file seconds."""
    config = session.config
    if not config.getoption("--update-file-durations") or hasattr(config, "workerinput") or not _measured_seconds:
        return
    import json

    table = {f: round(s, 2) for f, s in sorted(_measured_seconds.items())}
    FILE_DURATIONS.write_text(json.dumps(table, indent=1) + "\n")
