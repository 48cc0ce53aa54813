"""Progress reporting shared by the command line and the GUI's background jobs.

Long-running library functions take ``progress: ProgressFn | None``; they call it as
``progress(fraction, message)`` with ``fraction`` in [0, 1].  A callback may raise
:class:`relightviewer.errors.CancelledError` to stop the job (the GUI's cancel button does).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

__all__ = ["ProgressFn", "ConsoleProgress", "report"]

ProgressFn = Callable[[float, str], None]


def report(progress: ProgressFn | None, fraction: float, message: str = "") -> None:
    """Call ``progress`` if there is one (keeps call sites one line)."""
    if progress is not None:
        progress(min(max(float(fraction), 0.0), 1.0), message)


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
