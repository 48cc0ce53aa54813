"""One error hierarchy for everything a user can get wrong.

The command line catches :class:`RelightError`, prints its message on one line and exits
with status 2 (no traceback).  Library callers catch it like any exception.  Programming
errors are *not* ``RelightError``s and keep their tracebacks.
"""

from __future__ import annotations

__all__ = [
    "RelightError",
    "InputError",
    "OptionError",
    "FormatError",
    "ShapeMismatchError",
    "OutputError",
    "CancelledError",
]


class RelightError(Exception):
    """Base of all user-facing errors: the message says what is wrong and what to do."""


class InputError(RelightError, ValueError):
    """A missing file, a bad argument value, an inconsistent option combination."""


class OptionError(InputError):
    """A user error about one or more named options of a task, worded for any front end.

    The command line, the GUI's dialogs and library callers name the same option differently
    (``--rectify``, the *rectify corners* field, the ``corners`` argument), so the core never
    spells a flag.  ``template`` marks each option as ``{name}``; ``labels`` give the plain words
    used by default (``str(exc)``), and :meth:`worded` substitutes a front end's own names.

    Parameters
    ----------
    template : str
        The message, with ``{name}`` where option ``name`` is meant (replaced literally, so other
        braces, e.g. in a ``{face}`` file pattern, stay as they are).
    **labels : str
        ``name=plain words`` for every option in ``template``; the first is :attr:`option`.

    Examples
    --------
    >>> exc = OptionError("{size} '0x4': width and height must be positive", size="texture size")
    >>> str(exc)
    "texture size '0x4': width and height must be positive"
    >>> exc.worded({"size": "--size"})
    "--size '0x4': width and height must be positive"
    """

    def __init__(self, template: str, **labels: str):
        if not labels:
            raise TypeError("OptionError needs at least one option label")
        self.template = template
        self.labels = dict(labels)
        super().__init__(self.worded({}))

    @property
    def option(self) -> str:
        """The main option the message is about (the first label's name)."""
        return next(iter(self.labels))

    def worded(self, names) -> str:
        """The message with each option named by ``names[option]`` (plain words where absent)."""
        text = self.template
        for key, label in self.labels.items():
            text = text.replace("{" + key + "}", str(names.get(key, label)))
        return text


class FormatError(RelightError, ValueError):
    """A file exists but is not a valid file of its claimed or detected format."""


class ShapeMismatchError(InputError):
    """Arrays or images that must agree in size, channel count or bit depth do not."""


class OutputError(RelightError, OSError):
    """An output cannot be written (it would overwrite an input, the folder is missing, ...)."""


class CancelledError(RelightError):
    """A long-running job was cancelled by the user (GUI cancel button, Ctrl-C)."""
