"""One error hierarchy for everything a user can get wrong.

The command line catches :class:`RelightError`, prints its message on one line and exits
with status 2 (no traceback).  Library callers catch it like any exception.  Programming
errors are *not* ``RelightError``s and keep their tracebacks.
"""

from __future__ import annotations

__all__ = [
    "RelightError",
    "InputError",
    "FormatError",
    "ShapeMismatchError",
    "OutputError",
    "CancelledError",
]


class RelightError(Exception):
    """Base of all user-facing errors: the message says what is wrong and what to do."""


class InputError(RelightError, ValueError):
    """A missing file, a bad argument value, an inconsistent option combination."""


class FormatError(RelightError, ValueError):
    """A file exists but is not a valid file of its claimed or detected format."""


class ShapeMismatchError(InputError):
    """Arrays or images that must agree in size, channel count or bit depth do not."""


class OutputError(RelightError, OSError):
    """An output cannot be written (it would overwrite an input, the folder is missing, ...)."""


class CancelledError(RelightError):
    """A long-running job was cancelled by the user (GUI cancel button, Ctrl-C)."""
