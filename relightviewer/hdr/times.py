"""Exposure times: list files, EXIF, and the checks every bracket goes through.

List file format (Debevec's HDRShop lists and the NTU course lists look like this)::

    # Filename   exposure 1/shutter_speed
    DSC_0058.png 32        0.03125
    DSC_0059.png 1/250     250

One image per line: a file name and its exposure time in seconds (a decimal or a fraction such as
``1/250``).  ``#`` starts a comment; columns after the second are ignored.  If the last comment
line before the data names the second column ``1/shutter_speed`` (Debevec's own
``memorial.hdr_image_list.txt`` does), the numbers are read as *inverse* seconds.
"""

from __future__ import annotations

import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np

from relightviewer.errors import FormatError, InputError, OptionError

__all__ = [
    "MIN_TIME",
    "MAX_TIME",
    "time_problem",
    "HdrWarning",
    "parse_time",
    "read_exposure_list",
    "times_for_files",
    "check_times",
    "check_brightness_order",
    "MAX_EV_STEP",
    "exif_exposures",
    "ev_step_exposures",
]


#: Usable exposure times in seconds: far beyond any shutter (1/32000 s) or astro exposure, and
#: near enough to 1 s that ``ln Δt`` and the radiance ``~1/Δt`` stay finite in float32.
MIN_TIME, MAX_TIME = 1e-9, 1e6


def time_problem(seconds: float) -> str | None:
    """Why ``seconds`` is not a usable exposure time, or None."""
    if not np.isfinite(seconds) or seconds <= 0:
        return "must be a positive number of seconds"
    if not MIN_TIME <= seconds <= MAX_TIME:
        return f"is outside the usable {MIN_TIME:g} .. {MAX_TIME:g} s (a mistyped time?)"
    return None


class HdrWarning(UserWarning):
    """Something about a bracket looks wrong but the merge can go on (printed by the CLI)."""


def parse_time(text: str) -> float:
    """``"1/250"`` → 0.004, ``"0.5"`` → 0.5, ``"30"`` → 30.0; raises ``ValueError`` otherwise."""
    text = text.strip().rstrip("sS")
    if "/" in text:
        num, den = text.split("/", 1)
        return float(Fraction(num.strip() or "1") / Fraction(den.strip()))
    return float(text)


def read_exposure_list(path) -> dict[str, float]:
    """Read a list file; returns ``{file name: seconds}`` in file order.

    Raises :class:`FormatError` with the file and line number for a line that is not
    ``name seconds ...`` and for a name listed twice.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such exposure list file")
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from exc
    out: dict[str, float] = {}
    inverse = False
    for lineno, raw in enumerate(lines, start=1):
        stripped = raw.strip()
        if stripped.startswith("#"):
            if not out:
                cols = stripped.lstrip("#").split()
                inverse = len(cols) >= 2 and cols[1].lower().startswith("1/shutter")
            continue
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2:
            raise FormatError(f"{path}: line {lineno}: expected 'name seconds', found {line!r}")
        try:
            value = parse_time(parts[1])
        except (ValueError, ZeroDivisionError):
            raise FormatError(f"{path}: line {lineno}: {parts[1]!r} is not an exposure time") from None
        if inverse:
            value = 1.0 / value if value > 0 else float("nan")
        if not np.isfinite(value) or value <= 0:
            raise FormatError(f"{path}: line {lineno}: exposure time must be positive, got {parts[1]}")
        if time_problem(value):
            raise FormatError(f"{path}: line {lineno}: exposure time {parts[1]} {time_problem(value)}")
        if parts[0] in out:
            raise FormatError(f"{path}: line {lineno}: {parts[0]} is listed twice")
        out[parts[0]] = value
    if not out:
        raise FormatError(f"{path}: no 'name seconds' lines found")
    return out


def times_for_files(paths, list_file=None, exif_times=None) -> np.ndarray:
    """Exposure time of each image file, from a list file or else from EXIF.

    Parameters
    ----------
    paths : sequence of path-like
        The image files, in any order.
    list_file : path-like or None
        A list file; images are matched by file name (then by name without suffix).
    exif_times : sequence of float or None
        ``LdrImage.exposure_time`` of each image (``None`` entries allowed).

    Returns
    -------
    times : (P,) float64 seconds.
    """
    paths = [Path(p) for p in paths]
    if list_file is not None:
        table = read_exposure_list(list_file)
        by_stem = {Path(k).stem: v for k, v in table.items()}
        out = []
        for p in paths:
            if p.name in table:
                out.append(table[p.name])
            elif p.stem in by_stem:
                out.append(by_stem[p.stem])
            else:
                raise InputError(f"{p}: not listed in the exposure list {list_file}")
        return np.array(out, dtype=np.float64)
    exif_times = list(exif_times) if exif_times is not None else [None] * len(paths)
    _no_exif_time(paths, exif_times)
    return np.array(exif_times, dtype=np.float64)


def _no_exif_time(paths, exif_times) -> None:
    """The one-line error for images without an EXIF exposure time, naming both other ways."""
    missing = [str(p) for p, t in zip(paths, exif_times) if t is None]
    if missing:
        raise OptionError(
            f"{missing[0]}: no exposure time in EXIF"
            + (f" (nor in {len(missing) - 1} more)" if len(missing) > 1 else "")
            + "; give {times} (a list file, lines 'name seconds') or {ev_step} (the bracket's spacing in stops)",
            times="the exposure times", ev_step="the EV step",
        )


def _reference(values) -> float:
    """The most common value (ties: the first image's)."""
    uniq, counts = np.unique(values, return_counts=True)
    best = uniq[counts == counts.max()]
    return next(v for v in values if v in best)


def exif_exposures(paths, times, f_numbers=None, isos=None) -> tuple[np.ndarray, str]:
    """Relative exposure of each image from EXIF time × aperture × ISO.

    The sensor's code is proportional to ``radiance · t · ISO / N²`` (the EV100 relation
    ``EV100 = log2(N² / t) − log2(ISO / 100)``), so a bracket that varies aperture or ISO as well
    as the shutter merges correctly only with all three.  The exposures are *equivalent seconds at
    the bracket's reference aperture and ISO* (the most common ones, ties: the first image's):
    ``t · (ISO / ISO_ref) · (N_ref / N)²``.  A bracket with one aperture and one ISO therefore gets
    its plain times, as before.

    Parameters
    ----------
    paths : sequence of path-like (for messages)
    times : sequence of float or None, EXIF ExposureTime in seconds
    f_numbers, isos : sequences of float or None (EXIF FNumber, ISOSpeedRatings), or None

    Returns
    -------
    exposures : (P,) float64 equivalent seconds
    note : str
        What the exposures are made of, for the command's output ("" for plain times).

    Raises
    ------
    OptionError
        An image has no exposure time, or aperture/ISO vary while some image lacks them.
    """
    paths = [str(p) for p in paths]
    _no_exif_time(paths, times)
    t = np.asarray(times, dtype=np.float64)
    scale = np.ones_like(t)
    parts = []
    for values, what, power, fmt in ((f_numbers, "aperture", -2.0, "f/{:g}"), (isos, "ISO", 1.0, "ISO {:g}")):
        values = [None] * len(paths) if values is None else list(values)
        values = [v if v is not None and np.isfinite(v) and v > 0 else None for v in values]
        known = [v for v in values if v is not None]
        if not known or len(set(known)) == 1:
            continue  # absent everywhere or constant: the times alone order the bracket
        if len(known) < len(values):
            missing = paths[values.index(None)]
            seen = ", ".join(map(fmt.format, sorted(set(known))))
            raise OptionError(
                f"{missing}: no {what} in EXIF while the other images vary it ({seen}); "
                "give {times} (a list file of equivalent seconds) or {ev_step}",
                times="the exposure times", ev_step="the EV step",
            )
        ref = _reference(values)
        scale *= (np.asarray(values, dtype=np.float64) / ref) ** power
        parts.append(fmt.format(ref))
    if not parts:
        return t, ""
    return t * scale, ("exposures from EXIF time x aperture x ISO, in seconds at " + ", ".join(parts))


#: Largest ``--ev-step``: a bracket spaced wider than 6 stops leaves gaps no camera response bridges.
MAX_EV_STEP = 6.0


def ev_step_exposures(codes, step: float, names=None) -> tuple[np.ndarray, str]:
    """Exposures of an evenly spaced bracket without EXIF: ``2**(step * rank)``.

    Images are ranked by their mean code (a longer exposure is never darker, pixel by pixel), so
    the file order does not matter; the middle image gets 1 (relative seconds).

    Parameters
    ----------
    codes : list of P (H, W, 3) uint8/uint16 arrays
    step : float, stops between neighbouring exposures (0 < step <= :data:`MAX_EV_STEP`)
    names : names for messages

    Returns
    -------
    exposures : (P,) float64; note : str for the command's output
    """
    if not np.isfinite(step) or not 0 < step <= MAX_EV_STEP:
        raise OptionError(f"{{ev_step}} {step:g}: give the stops between exposures, 0 < STOPS <= {MAX_EV_STEP:g}",
                          ev_step="the EV step")
    names = list(names) if names is not None else [f"exposure {i}" for i in range(len(codes))]
    means = np.array(_mean_codes(codes))
    order = np.argsort(means, kind="stable")
    for a, b in zip(order[:-1], order[1:]):
        if means[a] == means[b]:
            raise OptionError(f"{names[a]} and {names[b]} are equally bright; {{ev_step}} cannot order them "
                              "(give {times})", ev_step="the EV step", times="the exposure times")
    rank = np.empty(len(codes))
    rank[order] = np.arange(len(codes))
    exposures = 2.0 ** (step * (rank - (len(codes) - 1) / 2.0))
    return exposures, f"exposures {step:g} stops apart, ordered by brightness (no EXIF times)"


def _mean_codes(codes) -> list[float]:
    """Mean code of each image on a subsample, in 8-bit units."""
    means = []
    for c in codes:
        step = max(1, int(np.sqrt(c.shape[0] * c.shape[1] / 40000)))
        sub = c[::step, ::step]
        scale = 255.0 / (65535.0 if sub.dtype == np.uint16 else 255.0)
        means.append(float(sub.mean()) * scale)
    return means


def check_times(times, names=None) -> np.ndarray:
    """Check exposure times: positive and within ``MIN_TIME .. MAX_TIME`` (error), distinct (warning).

    Returns ``(P,) float64``.
    """
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    names = list(names) if names is not None else [f"exposure {i}" for i in range(t.size)]
    for name, v in zip(names, t):
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"{name}: exposure time must be a positive number of seconds, got {v}")
        if time_problem(v):
            raise InputError(f"{name}: exposure time {v:g} s {time_problem(v)}")
    uniq, counts = np.unique(t, return_counts=True)
    if np.any(counts > 1):
        dup = uniq[counts > 1][0]
        which = [n for n, v in zip(names, t) if v == dup]
        warnings.warn(
            f"{', '.join(map(str, which))} share the exposure time {dup:g} s; check the list", HdrWarning,
            stacklevel=2,
        )
    return t


def check_brightness_order(codes, times, names=None, tolerance: float = 1.0) -> list[str]:
    """Warn when a longer exposure is darker than a shorter one (a wrong time or file).

    Compares mean codes on a subsample; a pair is reported when the longer exposure's mean is
    lower by more than ``tolerance`` codes (in 8-bit units).  Returns the warning texts.
    """
    t = np.asarray(times, dtype=np.float64)
    names = list(names) if names is not None else [f"exposure {i}" for i in range(t.size)]
    means = _mean_codes(codes)
    order = np.argsort(t, kind="stable")
    messages = []
    for a, b in zip(order[:-1], order[1:]):
        if t[b] > t[a] and means[b] < means[a] - tolerance:
            messages.append(
                f"{names[b]} ({t[b]:g} s) is darker than {names[a]} ({t[a]:g} s): mean code "
                f"{means[b]:.1f} < {means[a]:.1f}; are the exposure times right?"
            )
    for m in messages:
        warnings.warn(m, HdrWarning, stacklevel=2)
    return messages


def _format_time(seconds: float) -> str:
    """Seconds as a list file writes them: ``1/250`` for short exact fractions, else a decimal."""
    inv = 1.0 / seconds
    if seconds < 1 and abs(inv - round(inv)) < 1e-9 * inv:
        return f"1/{int(round(inv))}"
    return f"{seconds:.10g}"
