"""Background jobs for the viewer: worker threads with progress and cancel.

A job is a function ``fn(progress) -> result`` that follows the project's progress protocol
(:mod:`relightviewer.progress`): it calls ``progress(fraction, message)`` now and then.  The
callback the job receives records the fraction for the panel's progress bar and raises
:class:`relightviewer.errors.CancelledError` once the user pressed *Cancel*, which unwinds the
job at its next progress report.  Results are never applied from the worker thread: the GUI's
main thread calls :meth:`JobRunner.poll` once a frame and applies finished results there (GL
objects may only be touched from the thread that owns the context).

No GL or ImGui here; the runner is tested without a window.

Examples
--------
>>> import time
>>> runner = JobRunner()
>>> def work(progress):
...     for i in range(3):
...         progress(i / 3, f"step {i}")
...     return 42
>>> job = runner.submit("answer", work)
>>> job.wait(5.0)
True
>>> [(j.name, j.state, j.result) for j in runner.poll()]
[('answer', 'done', 42)]
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

from relightviewer.errors import CancelledError, RelightError

__all__ = ["Job", "JobRunner", "JOB_STATES"]

#: Life cycle of a job: ``running`` → one of ``done``, ``failed``, ``cancelled``.
JOB_STATES = ("running", "done", "failed", "cancelled")


class Job:
    """One background computation.

    Attributes
    ----------
    name : str
        Shown in the panel ("Merge exposures", "Open probe sky.hdr", ...).
    state : str
        One of :data:`JOB_STATES`.
    fraction : float
        Last reported progress in [0, 1].
    message : str
        Last reported progress message.
    result : Any
        The function's return value once ``state == "done"``.
    error : str or None
        One-line description when ``state`` is ``failed`` or ``cancelled``.
    traceback : str or None
        Full traceback for failures that are not :class:`RelightError` (programming errors).
    on_done : callable or None
        Called by :meth:`JobRunner.poll` on the main thread as ``on_done(job)``.
    after : Job or None
        A job whose result must be applied first: this job runs at once, but its ``on_done``
        waits until ``after`` has been handed back (e.g. a texture for a model being loaded).
    """

    def __init__(self, name: str, fn: Callable[[Callable[[float, str], None]], Any], on_done=None,
                 after: Job | None = None):  # fmt: skip
        self.name = name
        self.fn = fn
        self.on_done = on_done
        self.after = after
        self.state = "running"
        self.fraction = 0.0
        self.message = "starting"
        self.result: Any = None
        self.error: str | None = None
        self.traceback: str | None = None
        self.started = time.perf_counter()
        self.finished: float | None = None
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name=f"job: {name}", daemon=True)

    # -- called from the worker --------------------------------------------------------------
    def progress(self, fraction: float, message: str = "") -> None:
        """The progress callback handed to the job function (raises when cancelled)."""
        if self._cancel.is_set():
            raise CancelledError(f"{self.name}: cancelled")
        with self._lock:
            self.fraction = min(max(float(fraction), 0.0), 1.0)
            if message:
                self.message = str(message)

    def _run(self) -> None:
        try:
            result = self.fn(self.progress)
            if self._cancel.is_set():
                raise CancelledError(f"{self.name}: cancelled")
        except CancelledError as exc:
            self._finish("cancelled", error=str(exc) or f"{self.name}: cancelled")
        except RelightError as exc:
            self._finish("failed", error=str(exc))
        except Exception as exc:  # a bug, not a user error: keep the traceback for the console
            self._finish("failed", error=f"{type(exc).__name__}: {exc}", tb=traceback.format_exc())
        else:
            self._finish("done", result=result)

    def _finish(self, state: str, result=None, error: str | None = None, tb: str | None = None) -> None:
        with self._lock:
            self.result = result
            self.error = error
            self.traceback = tb
            if state == "done":
                self.fraction = 1.0
                self.message = "done"
            self.finished = time.perf_counter()
            self.state = state
        self._done.set()

    # -- called from the GUI -----------------------------------------------------------------
    def start(self) -> Job:
        self._thread.start()
        return self

    def cancel(self) -> None:
        """Ask the job to stop; it does at its next progress report."""
        self._cancel.set()

    @property
    def cancel_requested(self) -> bool:
        return self._cancel.is_set()

    @property
    def running(self) -> bool:
        return not self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the job has finished; returns False on timeout."""
        return self._done.wait(timeout)

    @property
    def elapsed(self) -> float:
        end = self.finished if self.finished is not None else time.perf_counter()
        return end - self.started

    def snapshot(self) -> tuple[float, str]:
        """``(fraction, message)`` read consistently (for the progress bar)."""
        with self._lock:
            return self.fraction, self.message

    def __repr__(self) -> str:
        return f"Job({self.name!r}, state={self.state!r}, fraction={self.fraction:.2f})"


class JobRunner:
    """Starts jobs on worker threads and hands finished ones back to the main thread."""

    def __init__(self):
        self._jobs: list[Job] = []

    def submit(self, name: str, fn, on_done=None, after: Job | None = None) -> Job:
        """Start ``fn(progress)`` on a new worker thread; ``on_done(job)`` runs in :meth:`poll`
        (after ``after``'s, when given)."""
        job = Job(name, fn, on_done=on_done, after=after)
        self._jobs.append(job)
        return job.start()

    @property
    def active(self) -> list[Job]:
        """Jobs still running, oldest first."""
        return [j for j in self._jobs if j.running]

    def holds(self, job: Job) -> bool:
        """Whether ``job`` is still here: running, or finished but not yet handed back by
        :meth:`poll` (its ``on_done`` not yet applied)."""
        return job in self._jobs

    def poll(self) -> list[Job]:
        """Remove finished jobs, call their ``on_done`` (main thread) in submission order — a
        job submitted ``after`` another waits for it — and return them."""
        handed: list[Job] = []
        progressed = True
        while progressed:
            progressed = False
            for job in list(self._jobs):
                if job.running or (job.after is not None and job.after in self._jobs):
                    continue
                self._jobs.remove(job)
                handed.append(job)
                progressed = True
                if job.on_done is not None:
                    job.on_done(job)
        return handed

    def cancel_all(self) -> None:
        for job in self._jobs:
            job.cancel()

    def wait_all(self, timeout: float | None = None) -> bool:
        """Wait for every job (tests, shutdown); False if one is still running at the timeout."""
        deadline = None if timeout is None else time.perf_counter() + timeout
        for job in list(self._jobs):
            left = None if deadline is None else max(0.0, deadline - time.perf_counter())
            if not job.wait(left):
                return False
        return True
