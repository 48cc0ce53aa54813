"""Text the front ends parse into task options: one parser per kind of value, shared by the
command line (``commands/*.py``) and the GUI's tool dialogs (``gui/tools.py``).

Every parser raises :class:`~relightviewer.errors.OptionError` about a named option and words it
without any front end's syntax; the CLI prints it with its flag (``--rectify '1,2,3': ...``),
the GUI with the dialog's field label (``rectify corners '1,2,3': ...``).  The parsers that the
core keeps for its own string arguments (corners, texture sizes, linearisation specs, rotations)
are reached through here too, imported on first use so that ``relightviewer --help`` stays light.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from relightviewer.errors import OptionError

__all__ = [
    "parse_times",
    "parse_circle",
    "parse_ints",
    "parse_numbers",
    "parse_corners",
    "parse_size",
    "parse_linearize",
    "parse_rotation",
    "parse_number",
    "parse_exposure",
]


def parse_times(text: str, option: str = "times", label: str = "exposure times") -> Path | tuple[float, ...]:
    """An exposure list file (when ``text`` names an existing file) or exposure times in seconds
    separated by commas or spaces (``"1/250,1/60 1/15"``).

    Returns
    -------
    Path or tuple of float
        The list file, or the times (each finite and > 0).
    """
    from relightviewer.hdr.times import parse_time

    text = str(text).strip()
    if Path(text).expanduser().is_file():
        return Path(text).expanduser()
    try:
        times = tuple(parse_time(t) for t in text.replace(",", " ").split())
    except (ValueError, ZeroDivisionError):
        times = ()
    if not times or not all(np.isfinite(t) and t > 0 for t in times):
        raise OptionError(f"{{{option}}} {text!r}: not an exposure list file nor exposure times in seconds "
                          "such as 1/250,1/60", **{option: label})  # fmt: skip
    return times


def parse_circle(text: str, option: str = "circle", label: str = "circle") -> tuple[float, float, float]:
    """``"CX,CY,R"`` (pixels) → ``(cx, cy, r)`` with ``r > 0``."""
    try:
        v = [float(x) for x in str(text).split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not all(np.isfinite(v)) or v[2] <= 0:
        raise OptionError(f"{{{option}}} {text!r}: give CX,CY,R in pixels, e.g. 634,633,630", **{option: label})
    return v[0], v[1], v[2]


def parse_ints(text: str, n: int, option: str, label: str) -> tuple[int, ...]:
    """``n`` integers separated by commas (``"0,0,255"``)."""
    try:
        vals = tuple(int(v) for v in str(text).replace(" ", "").split(","))
    except ValueError:
        vals = ()
    if len(vals) != n:
        raise OptionError(f"{{{option}}} needs {n} integers separated by commas, got {text!r}", **{option: label})
    return vals


def parse_numbers(text: str, option: str, label: str) -> tuple[float, ...]:
    """Numbers separated by commas (``"0.25,0.5,1"``); at least one."""
    try:
        vals = tuple(float(v) for v in str(text).split(",") if v.strip())
    except ValueError:
        vals = ()
    if not vals:
        raise OptionError(f"{{{option}}} {text!r}: give numbers separated by commas", **{option: label})
    return vals


def parse_corners(text: str) -> np.ndarray:
    """Rectify corners ``"X1,Y1,...,X4,Y4"`` → ``(4, 2)`` float64 (option ``corners``); see
    :func:`relightviewer.intrinsic.rectify.parse_corners`."""
    from relightviewer.intrinsic.rectify import parse_corners as parse

    return parse(text)


def parse_size(text: str) -> tuple[int, int]:
    """A texture size ``"WxH"`` → ``(W, H)`` (option ``size``); see
    :func:`relightviewer.intrinsic.rectify.parse_size`."""
    from relightviewer.intrinsic.rectify import parse_size as parse

    return parse(text)


def parse_linearize(text: str):
    """A linearisation spec (``none``, ``srgb``, ``gamma:G``, a response curve ``.csv``) → a
    :class:`~relightviewer.intrinsic.linearize.Linearizer` (option ``linearize``)."""
    from relightviewer.intrinsic.linearize import parse_linearize as parse

    return parse(text)


def parse_rotation(text: str) -> tuple[float, float, float]:
    """``"YAW[,PITCH[,ROLL]]"`` in degrees → three floats (option ``rotation``); see
    :func:`relightviewer.probe.rotation.parse_rotation`."""
    from relightviewer.probe.rotation import parse_rotation as parse

    return parse(text)


def parse_number(text: str, option: str, label: str, problem: str = "not a number") -> float:
    """One number (``"2.2"``); its range is the option's own check."""
    try:
        return float(str(text).strip())
    except ValueError:
        raise OptionError(f"{{{option}}} {text!r}: {problem}", **{option: label}) from None


def parse_exposure(text: str, option: str = "exposure", label: str = "exposure") -> float | str:
    """``"auto"`` or stops (``"-3.5"``) → ``"auto"`` or a float (range-checked by the options)."""
    if str(text).strip().lower() == "auto":
        return "auto"
    return parse_number(text, option, label, "give stops (e.g. -3.5) or auto")
