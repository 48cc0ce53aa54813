"""Checks shared by the task options (private): every message names its option through
:class:`~relightviewer.errors.OptionError`, so the CLI prints its flag and the GUI its field."""

from __future__ import annotations

import math
from collections.abc import Iterable
from numbers import Integral, Real
from pathlib import Path

from relightviewer.errors import InputError, OptionError

__all__ = ["set_field", "as_path", "as_paths", "check_choice", "check_int", "check_number", "check_tuple",
           "check_output_folder", "check_size_budget"]


def set_field(options, name: str, value) -> None:
    """Normalise a field of a frozen options dataclass in ``__post_init__``."""
    object.__setattr__(options, name, value)


def as_path(value) -> Path | None:
    """``None`` or a :class:`~pathlib.Path` (strings are accepted and converted)."""
    if value is None:
        return None
    if isinstance(value, str | Path):
        return Path(value)
    raise TypeError(f"expected a path, got {type(value).__name__}")


def as_paths(values: Iterable) -> tuple[Path, ...]:
    """A tuple of paths from any iterable of paths or strings (a single path is refused)."""
    if isinstance(values, str | Path):
        raise TypeError("expected a sequence of paths, got a single path")
    return tuple(Path(v) for v in values)


def check_choice(value: str, choices: Iterable[str], option: str, label: str) -> str:
    """``value`` if it is one of ``choices``; otherwise an :class:`OptionError`."""
    choices = tuple(choices)
    if value not in choices:
        raise OptionError(f"{{{option}}} {value!r}: must be one of {', '.join(choices)}", **{option: label})
    return value


def check_int(value, option: str, label: str, *, minimum: int, problem: str, optional: bool = False,
              maximum: int | None = None) -> int | None:
    """An integer in ``[minimum, maximum]`` (``None`` passes when ``optional``); ``problem`` ends the message."""
    if value is None and optional:
        return None
    if (isinstance(value, bool) or not isinstance(value, Integral) or value < minimum
            or (maximum is not None and value > maximum)):
        raise OptionError(f"{{{option}}} {value}: {problem}", **{option: label})
    return int(value)


def check_number(value, option: str, label: str, *, problem: str, minimum: float | None = None,
                 maximum: float | None = None, strict: bool = False, optional: bool = False) -> float | None:
    """A finite real number in ``[minimum, maximum]`` (open at ``minimum`` when ``strict``)."""
    if value is None and optional:
        return None
    ok = not isinstance(value, bool) and isinstance(value, Real) and math.isfinite(float(value))
    if ok and minimum is not None:
        ok = float(value) > minimum if strict else float(value) >= minimum
    if ok and maximum is not None:
        ok = float(value) <= maximum
    if not ok:
        raise OptionError(f"{{{option}}} {value}: {problem}", **{option: label})
    return float(value)


def check_tuple(value, n: int, option: str, label: str, *, kind=float, what: str = "numbers") -> tuple | None:
    """``None`` or a tuple of ``n`` finite numbers converted by ``kind`` (``int`` or ``float``)."""
    if value is None:
        return None
    try:
        items = tuple(value)
    except TypeError:
        raise OptionError(f"{{{option}}}: expected {n} {what}, got {value!r}", **{option: label}) from None
    good = len(items) == n and all(
        not isinstance(v, bool) and isinstance(v, Integral if kind is int else Real) and math.isfinite(float(v))
        for v in items
    )
    if not good:
        raise OptionError(f"{{{option}}}: expected {n} finite {what}, got {value!r}", **{option: label})
    return tuple(kind(v) for v in items)


def check_output_folder(path: Path | None) -> None:
    """An output's folder must exist (the task writes into it, it does not create it)."""
    if path is not None and str(path.parent) and not path.parent.is_dir():
        raise InputError(f"{path}: the folder {path.parent} does not exist")


def check_size_budget(size: int | None, layout: str, option: str = "size", label: str = "size", *,
                      scale: int = 1) -> None:
    """A probe of ``size`` in ``layout`` (``scale`` times that many pixels: several levels or maps)
    must fit the memory budget (:func:`relightviewer.imageio.budget.check_output_size`)."""
    if size is None:
        return
    from relightviewer.imageio.budget import check_output_size
    from relightviewer.probe.layouts import layout_pixels

    check_output_size(scale * layout_pixels(layout, size), option, label, value=size)
