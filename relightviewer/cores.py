"""How many CPU cores this process may use, and how many are idle right now (stdlib only: the
command-line paths import it before numpy).

Used to decide whether a second thread pays: the decode prefetch of ``hdr merge``
(:func:`relightviewer.imageio.ldr.prefetch_ldr`), its second merge thread
(:func:`relightviewer.hdr.merge.lut_merge`) and the occlusion's ray-casting threads
(:mod:`relightviewer.lighting.occlusion`); and :func:`single_threaded_blas`, which keeps small
dense solves (the HDR response) and the occlusion's matrix products off BLAS's thread pool.
"""

from __future__ import annotations

import os

__all__ = ["usable_cores", "idle_cores", "single_threaded_blas"]


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity; ``os.cpu_count()`` where the
    platform has none), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def idle_cores() -> int:
    """Cores with nothing to run right now: :func:`usable_cores` minus the runnable threads that
    ``/proc/loadavg`` counts (this one included); all but this thread's core where it cannot be read.

    A helper thread pays only on an idle core: on a busy machine it takes time from the main
    thread (``hdr merge`` of 8 PNGs was ~5 % slower with a decoding thread at load 5 on 2 cores,
    ~6 % faster at load 1-3; benchmarks/hdr.md)."""
    try:
        with open("/proc/loadavg") as f:
            running = int(f.read().split()[3].split("/")[0])
    except (OSError, ValueError, IndexError):
        running = 1
    return max(0, usable_cores() - max(running, 1))


def single_threaded_blas():
    """Limit the BLAS libraries loaded in this process (OpenBLAS, MKL, BLIS) to one thread inside
    the block (a context manager), restoring their thread counts after it.

    Small dense factorisations are much faster on one core than through a thread pool, whose
    threads must start (the first call) and, on a machine busy with other work, wait for a core.
    The loaded libraries are looked up once (threadpoolctl's scan: ~7 ms, plus ~3 ms for its
    import) and kept; they are looked up again when modules have been imported since (one
    loaded later, scipy's own OpenBLAS say, is limited too).
    """
    return _blas_controller().limit(limits=1, user_api="blas")


_BLAS_CONTROLLER: list = [None, -1]  # [threadpoolctl.ThreadpoolController, len(sys.modules) when made]


def _blas_controller():
    """The process's ``ThreadpoolController``, made again after any import (a new extension module
    may have loaded a BLAS library): ``len(sys.modules)`` only grows while a program imports."""
    import sys

    n = len(sys.modules)
    if _BLAS_CONTROLLER[0] is None or _BLAS_CONTROLLER[1] != n:
        from threadpoolctl import ThreadpoolController

        _BLAS_CONTROLLER[0] = ThreadpoolController()
        _BLAS_CONTROLLER[1] = len(sys.modules)  # threadpoolctl's own import counts
    return _BLAS_CONTROLLER[0]
