"""Progress reporting shared by the command line and the GUI's background jobs.

Long-running library functions take ``progress: ProgressFn | None``; they call it as
``progress(fraction, message)`` with ``fraction`` in [0, 1].  A callback may raise
:class:`relightviewer.errors.CancelledError` to stop the job (the GUI's cancel button does).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

__all__ = ["ProgressFn", "ConsoleProgress", "report", "sub_range"]

ProgressFn = Callable[[float, str], None]


def report(progress: ProgressFn | None, fraction: float, message: str = "") -> None:
    """Call ``progress`` if there is one (keeps call sites one line)."""
    if progress is not None:
        progress(min(max(float(fraction), 0.0), 1.0), message)


def sub_range(progress: ProgressFn | None, lo: float, hi: float) -> ProgressFn | None:
    """``progress`` restricted to the stage ``[lo, hi]`` of a longer job.

    Parameters
    ----------
    progress : callable or None
        The job's callback, ``progress(fraction, message)``.
    lo, hi : float
        The stage's start and end as fractions of the whole job, ``0 <= lo <= hi <= 1``.

    Returns
    -------
    callable or None
        ``None`` when ``progress`` is None (so the result can be passed straight on); otherwise a
        callback that maps a stage fraction ``f`` in [0, 1] (clamped) to ``lo + (hi - lo) * f`` and
        passes the message through unchanged.
    """
    if progress is None:
        return None
    lo, hi = float(lo), float(hi)

    def stage(fraction: float, message: str = "") -> None:
        f = min(max(float(fraction), 0.0), 1.0)
        progress(lo + (hi - lo) * f, message)

    return stage


class ConsoleProgress:
    """A one-line progress bar on stderr, redrawn at most 10 times a second.

    Quiet when ``enabled`` is False (``--quiet``).  On a non-terminal stream it prints one line
    per new message instead of redrawing.
    """

    def __init__(self, label: str, enabled: bool = True, stream=None):
        self.label = label
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self._last_draw = 0.0
        self._last_message = None
        self._start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, fraction: float, message: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._tty:
            if now - self._last_draw < 0.1 and fraction < 1.0:
                return
            self._last_draw = now
            filled = int(round(24 * fraction))
            bar = "#" * filled + "-" * (24 - filled)
            self.stream.write(f"\r{self.label}: [{bar}] {100 * fraction:5.1f}% {message[:40]:<40}")
            if fraction >= 1.0:
                self.stream.write(f"  {now - self._start:.2f} s\n")
            self.stream.flush()
        elif message != self._last_message or fraction >= 1.0:
            self._last_message = message
            self.stream.write(f"{self.label}: {100 * fraction:5.1f}% {message}\n")
            self.stream.flush()
