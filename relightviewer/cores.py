"""How many CPU cores this process may use, and how many are idle right now (stdlib only: the
command-line paths import it before numpy).

Used to decide whether a second thread pays: the decode prefetch of ``hdr merge``
(:func:`relightviewer.imageio.ldr.prefetch_ldr`), its second merge thread
(:func:`relightviewer.hdr.merge.lut_merge`) and the occlusion's ray-casting threads
(:mod:`relightviewer.lighting.occlusion`).
"""

from __future__ import annotations

import os

__all__ = ["usable_cores", "idle_cores"]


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
