"""Time-of-day lighting: interpolate a day's sequence of light probes, moving the sun.

Given probes captured at known local solar times (the default scene's skies, whose
``scene.json`` entries carry ``"time"`` in hours, or a user's folder plus a times file),
:class:`TimeOfDay` answers ``at(hour)`` with a :class:`LightingState` between the two
neighbouring probes ``i`` and ``j = i + 1``, ``w = (hour − t_i) / (t_j − t_i)``:

* Each probe is split once, when the sequence is built, into a sun
  (:func:`relightviewer.diffuse.sun.split_sun`, a :class:`~relightviewer.diffuse.sun.SunInfo`)
  and a sun-free remainder, and the remainder's SH projection is cached.
* The remainders are cross-faded, ``(1 − w) R_i + w R_j``, and so are their SH coefficients
  (irradiance is linear in radiance: :mod:`relightviewer.lighting.blend`).
* The sun is **moved**, not cross-faded — a cross-fade would show two half-bright suns and cast
  two half-dark shadows.  Its direction follows the solar path: when three or more probes have
  a sun, the suns' plane is fitted (the sun's daily path is a circle about the celestial pole,
  :class:`SolarPath`) and the direction is interpolated in height and hour angle about that
  axis; otherwise along the great circle between the two suns (spherical linear
  interpolation).  Its irradiance at normal incidence ``E_sun`` (the sun's power) and its solid
  angle ``Ω`` are interpolated linearly, and ``L_sun = E_sun / Ω``.  So the state's total power
  (remainder + sun) is exactly the linear blend of the neighbours' — the same as a plain
  cross-fade of the full probes — and only the sun's position differs.
* When only one of the two neighbours has a sun (clouds), that sun fades with its weight and
  keeps its direction (or follows the fitted path at its fitted rate, when there is one).

``at()`` is cheap — a few multiply-adds on (9, 3) arrays and a (3,) direction; the cross-faded
remainder probe, the one large array, is computed only when :attr:`LightingState.probe_latlong`
is first read (a renderer can instead blend the two cached remainders on the GPU with
:attr:`LightingState.lower`, :attr:`~LightingState.upper` and :attr:`~LightingState.weight`).
See ``benchmarks/lighting.md``.

Times file (:func:`read_times_file`): one probe per line, ``name hours`` — the file name
relative to the folder, then the local solar time as decimal hours (``13.5``) or ``HH:MM``;
``#`` starts a comment, blank lines are skipped::

    # College 8, 21 March
    sky_0800.hdr  8
    sky_1000.hdr  10:00
    sky_1200.hdr  12.0

References
----------
J. A. Duffie and W. A. Beckman, *Solar Engineering of Thermal Processes*, §1.6 (the sun's path:
constant declination, hour angle 15° per hour).  K. Shoemake, "Animating rotation with
quaternion curves", SIGGRAPH 1985 (spherical linear interpolation).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from relightviewer.diffuse.exact import LUMINANCE
from relightviewer.diffuse.sh import sh_irradiance_coeffs, sh_project
from relightviewer.diffuse.sun import SunInfo, split_sun
from relightviewer.errors import FormatError, InputError, ShapeMismatchError
from relightviewer.progress import ProgressFn, report, sub_range

__all__ = [
    "TimeOfDay",
    "LightingState",
    "SolarPath",
    "fit_solar_path",
    "slerp",
    "interpolate_sun",
    "read_times_file",
    "paint_sun",
    "DEFAULT_TIMES_FILE",
    "PATH_MAX_RESIDUAL_DEG",
    "PATH_RATE_RANGE",
]

#: Times file looked for in a folder when none is named.
DEFAULT_TIMES_FILE = "times.txt"

#: Largest RMS distance (degrees) of the suns from the fitted path circle for it to be used.
PATH_MAX_RESIDUAL_DEG = 1.0

#: Hour-angle rates (degrees per hour) accepted as the sun's: 15 °/h in solar time; the margin
#: allows clock time and detection noise.  Anything else is not one day's sun (great circle then).
PATH_RATE_RANGE = (12.0, 18.0)

_HHMM = re.compile(r"^(\d{1,2}):(\d{2})$")


# --------------------------------------------------------------------------- directions


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if not n > 0:
        raise InputError(f"a direction must be a non-zero vector, got {v.tolist()}")
    return v / n


def slerp(a, b, t: float) -> np.ndarray:
    """Spherical linear interpolation between unit vectors ``a`` and ``b`` (``(3,)`` float64).

    Constant angular speed along the shorter great-circle arc; ``t = 0`` gives ``a``, ``t = 1``
    gives ``b``.  Antipodal inputs (no unique arc) raise :class:`InputError`.
    """
    a, b = _unit(a), _unit(b)
    c = float(np.clip(a @ b, -1.0, 1.0))
    if c < -1.0 + 1e-12:
        raise InputError("cannot interpolate between opposite directions (no unique great circle)")
    omega = math.acos(c)
    if omega < 1e-9:
        return _unit((1.0 - t) * a + t * b)
    s = math.sin(omega)
    return _unit((math.sin((1.0 - t) * omega) * a + math.sin(t * omega) * b) / s)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class SolarPath:
    """The sun's daily path fitted to detected sun directions: a circle about ``axis``.

    Over a day the declination is constant, so the sun moves on the circle ``d · p = c`` about
    the celestial pole ``p`` at a constant hour-angle rate (15° per hour).  A direction is
    written as its height ``c = d·p`` and its angle ``ψ`` about ``p``
    (:meth:`coordinates`); interpolation is linear in both.

    Attributes
    ----------
    axis : (3,) float64
        Unit normal of the fitted plane (the celestial pole, up to sign).
    height : float
        Mean ``d · axis`` of the suns (``sin`` of the declination, up to sign).
    residual_deg : float
        RMS distance of the suns from the fitted circle, degrees.
    rate_deg_per_hour : float
        Least-squares ``dψ/dt`` of the suns (±15 for a real sun; the sign depends on ``axis``).
    """

    axis: np.ndarray
    height: float
    residual_deg: float
    rate_deg_per_hour: float
    _e1: np.ndarray
    _e2: np.ndarray

    def coordinates(self, direction) -> tuple[float, float]:
        """``(c, ψ)``: height along the axis and angle (radians) about it."""
        d = _unit(direction)
        return float(d @ self.axis), math.atan2(float(d @ self._e2), float(d @ self._e1))

    def direction(self, height: float, angle: float) -> np.ndarray:
        """Unit vector of height ``c`` and angle ``ψ`` (inverse of :meth:`coordinates`)."""
        c = float(np.clip(height, -1.0, 1.0))
        r = math.sqrt(max(0.0, 1.0 - c * c))
        return _unit(c * self.axis + r * (math.cos(angle) * self._e1 + math.sin(angle) * self._e2))

    def between(self, a, b, t: float) -> np.ndarray:
        """Direction a fraction ``t`` of the way from sun direction ``a`` to ``b`` along the path."""
        ca, pa = self.coordinates(a)
        cb, pb = self.coordinates(b)
        return self.direction((1.0 - t) * ca + t * cb, pa + t * _wrap(pb - pa))

    def advance(self, a, hours: float) -> np.ndarray:
        """Sun direction ``a`` moved ``hours`` along the path at the fitted rate."""
        c, p = self.coordinates(a)
        return self.direction(c, p + math.radians(self.rate_deg_per_hour) * hours)


def fit_solar_path(directions, times, *, max_residual_deg: float = PATH_MAX_RESIDUAL_DEG) -> SolarPath | None:
    """Fit the sun's path (a circle on the sphere) to sun directions seen at ``times`` (hours).

    Needs at least three suns spread over more than 2° that move monotonically about the fitted
    axis at a solar rate (:data:`PATH_RATE_RANGE`, 15 °/h); returns ``None`` when they do not
    (too few, clustered, noisy beyond ``max_residual_deg``, going back and forth, or moving at
    a rate no sun has — probes from different days or places) — :func:`interpolate_sun` then
    uses the great circle.

    Parameters
    ----------
    directions : (N, 3) array_like
        Unit vectors towards the sun.
    times : (N,) array_like
        Capture times in hours, increasing.
    """
    d = np.asarray(directions, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if d.ndim != 2 or d.shape[1] != 3 or t.shape != (d.shape[0],):
        raise ShapeMismatchError(f"solar path fit needs (N, 3) directions and (N,) times, got {d.shape} and {t.shape}")
    if d.shape[0] < 3:
        return None
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    centre = d.mean(axis=0)
    evals, evecs = np.linalg.eigh((d - centre).T @ (d - centre))
    spread = math.sqrt(max(evals[1], 0.0) / d.shape[0])
    if spread < math.radians(1.0):  # suns within ~2° of one another (or on a line): no circle
        return None
    axis = evecs[:, 0]
    heights = d @ axis
    height = float(heights.mean())
    residual = float(np.sqrt(np.mean((heights - height) ** 2)))
    if math.degrees(residual) > max_residual_deg:
        return None
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _unit(helper - (helper @ axis) * axis)
    e2 = np.cross(axis, e1)
    psi = np.unwrap(np.arctan2(d @ e2, d @ e1))
    steps = np.diff(psi)
    if not (np.all(steps > 0) or np.all(steps < 0)):
        return None
    rate = float(np.polyfit(t, psi, 1)[0]) if np.ptp(t) > 0 else 0.0
    if not PATH_RATE_RANGE[0] <= abs(math.degrees(rate)) <= PATH_RATE_RANGE[1]:
        return None
    return SolarPath(axis, height, math.degrees(residual), math.degrees(rate), e1, e2)


# --------------------------------------------------------------------------- the sun


def _lerp(a, b, t: float):
    return (1.0 - t) * np.asarray(a, dtype=np.float64) + t * np.asarray(b, dtype=np.float64)


def _sun_like(sun: SunInfo, direction: np.ndarray, scale: float, remainder_power: float | None) -> SunInfo:
    irradiance = scale * np.asarray(sun.irradiance, dtype=np.float64)
    return _make_sun(direction, sun.solid_angle, irradiance, scale * sun.peak, sun.pixels, sun.fill, remainder_power,
                     sun.power_fraction)


def _make_sun(direction, solid_angle, irradiance, peak, pixels, fill, remainder_power, fallback_fraction) -> SunInfo:
    solid_angle = float(solid_angle)
    irradiance = np.maximum(np.asarray(irradiance, dtype=np.float64), 0.0)
    sun_power = float(irradiance @ LUMINANCE)
    if remainder_power is not None:
        total = sun_power + remainder_power
        fraction = sun_power / total if total > 0 else 0.0
    else:
        fraction = float(fallback_fraction)
    return SunInfo(
        direction=_unit(direction),
        solid_angle=solid_angle,
        radiance=irradiance / solid_angle,
        irradiance=irradiance,
        angular_radius=float(np.arccos(np.clip(1.0 - solid_angle / (2.0 * np.pi), -1.0, 1.0))),
        peak=float(peak),
        pixels=int(pixels),
        fill=np.asarray(fill, dtype=np.float64),
        power_fraction=fraction,
    )


def interpolate_sun(
    sun_a: SunInfo | None,
    sun_b: SunInfo | None,
    t: float,
    *,
    path: SolarPath | None = None,
    hours: float = 0.0,
    remainder_power: float | None = None,
) -> SunInfo | None:
    """One sun a fraction ``t`` of the way from ``sun_a`` to ``sun_b`` (never two half-suns).

    Parameters
    ----------
    sun_a, sun_b : SunInfo or None
        The suns of the two neighbouring probes (``None``: no sun in that probe).
    t : float in [0, 1]
        Weight of ``sun_b``.
    path : SolarPath, optional
        Interpolate the direction along it (default: the great circle).
    hours : float
        Time from probe A to probe B (moves a lone sun along ``path``).
    remainder_power : float, optional
        Luminous power ``Σ Y Δω`` of the blended sun-free remainder, for ``power_fraction``.

    Returns
    -------
    SunInfo or None
        Both suns: direction along ``path`` or the great circle, irradiance ``E`` and solid
        angle ``Ω`` interpolated linearly, radiance ``E / Ω``, peak/fill/pixels interpolated.
        One sun: it, its irradiance scaled by its weight (``1 − t`` or ``t``), at its own
        direction (moved along ``path`` at the fitted rate when there is one).  ``None`` when
        neither probe has a sun or the only sun has weight 0.
    """
    if not 0.0 <= t <= 1.0:
        raise InputError(f"sun interpolation weight must be in [0, 1], got {t}")
    if sun_a is None and sun_b is None:
        return None
    if sun_a is not None and sun_b is not None:
        if path is not None:
            direction = path.between(sun_a.direction, sun_b.direction, t)
        else:
            direction = slerp(sun_a.direction, sun_b.direction, t)
        return _make_sun(
            direction,
            _lerp(sun_a.solid_angle, sun_b.solid_angle, t),
            _lerp(sun_a.irradiance, sun_b.irradiance, t),
            _lerp(sun_a.peak, sun_b.peak, t),
            round(float(_lerp(sun_a.pixels, sun_b.pixels, t))),
            _lerp(sun_a.fill, sun_b.fill, t),
            remainder_power,
            _lerp(sun_a.power_fraction, sun_b.power_fraction, t),
        )
    if sun_a is not None:
        scale, sun, moved = 1.0 - t, sun_a, t * hours
    else:
        scale, sun, moved = t, sun_b, -(1.0 - t) * hours
    if scale <= 0.0:
        return None
    direction = path.advance(sun.direction, moved) if path is not None else np.asarray(sun.direction, np.float64)
    return _sun_like(sun, direction, scale, remainder_power)


def paint_sun(latlong, sun: SunInfo | None) -> np.ndarray:
    """A copy of a sun-free lat-long probe with ``sun`` put back (for display or re-export).

    The sun's irradiance ``E`` goes into the pixel containing its direction as radiance
    ``E / Δω_pixel``, so the painted probe carries exactly the sun's power (its irradiance on
    any plane facing the sun is ``E cos θ`` to within the pixel's size).  ``(H, W, 3)`` float32.
    """
    from relightviewer.probe.layouts import direction_to_latlong

    out = np.array(latlong, dtype=np.float32, copy=True)
    if sun is None:
        return out
    height, width = out.shape[:2]
    x, y = direction_to_latlong(np.asarray(sun.direction, dtype=np.float64)[None], height, width)
    col = int(np.floor(float(np.ravel(x)[0]))) % width
    row = min(max(int(np.floor(float(np.ravel(y)[0]))), 0), height - 1)
    t0, t1 = math.pi * row / height, math.pi * (row + 1) / height
    omega = (2.0 * math.pi / width) * (math.cos(t0) - math.cos(t1))
    out[row, col] += (np.asarray(sun.irradiance, dtype=np.float64) / omega).astype(np.float32)
    return out


# --------------------------------------------------------------------------- the state


class LightingState:
    """The lighting at one time of day (returned by :meth:`TimeOfDay.at`).

    Attributes
    ----------
    hour : float
        The hour asked for (after clamping).
    lower, upper : int
        Indices (into :attr:`TimeOfDay.times`) of the two neighbouring probes (equal at a
        capture time or with a single probe).
    weight : float
        Weight of ``upper`` (``0`` at ``times[lower]``).
    radiance_sh : (K, 3) float64
        SH radiance coefficients of the sun-free remainder (project basis,
        :mod:`relightviewer.diffuse.sh`).
    irradiance_sh : (K, 3) float32
        Irradiance coefficients ``E_k`` of the remainder (with the sequence's window): the
        renderer's uniform; ``E(n) = max(0, Σ_k E_k Y_k(n))``.
    sun : SunInfo or None
        The one sun at this hour (use :func:`relightviewer.lighting.sun_as_directional_light`).
    probe_latlong : (H, 2H, 3) float32
        The cross-faded sun-free remainder (computed on first access, then kept).
    """

    __slots__ = ("hour", "lower", "upper", "weight", "radiance_sh", "irradiance_sh", "sun", "_remainders", "_probe")

    def __init__(self, hour, lower, upper, weight, radiance_sh, irradiance_sh, sun, remainders):
        self.hour = float(hour)
        self.lower = int(lower)
        self.upper = int(upper)
        self.weight = float(weight)
        self.radiance_sh = radiance_sh
        self.irradiance_sh = irradiance_sh
        self.sun = sun
        self._remainders = remainders
        self._probe = None

    @property
    def probe_latlong(self) -> np.ndarray:
        """The sun-free remainder at this hour, ``(H, 2H, 3)`` float32 (cross-faded once, cached)."""
        if self._probe is None:
            a = self._remainders[self.lower]
            w = self.weight
            if w == 0.0 or self.lower == self.upper:
                self._probe = a.copy()
            elif w == 1.0:
                self._probe = self._remainders[self.upper].copy()
            else:
                out = np.multiply(a, np.float32(1.0 - w))
                out += np.float32(w) * self._remainders[self.upper]
                self._probe = out
        return self._probe

    def probe_with_sun(self) -> np.ndarray:
        """:attr:`probe_latlong` with the sun painted back (:func:`paint_sun`), for display."""
        return paint_sun(self.probe_latlong, self.sun)

    def __repr__(self) -> str:
        sun = "no sun" if self.sun is None else (
            "sun at elevation " + f"{math.degrees(math.asin(float(np.clip(self.sun.direction[1], -1, 1)))):.1f}°")
        return (f"LightingState(hour={self.hour:.3f}, probes {self.lower}->{self.upper} weight {self.weight:.3f}, "
                f"{sun})")


# --------------------------------------------------------------------------- the sequence


def _as_latlong(image, name: str) -> np.ndarray:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[1] != 2 * arr.shape[0] or arr.shape[0] < 1:
        raise ShapeMismatchError(f"{name}: time of day needs lat-long (H, 2H, 3) probes, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.floating):
        raise InputError(f"{name}: a probe must hold float radiance, not {arr.dtype}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: the probe contains NaN or infinite pixels; repair or re-read it")
    return arr.astype(np.float32, copy=False)


def _luminous_power(latlong: np.ndarray) -> float:
    from relightviewer.diffuse.exact import latlong_pixel_moments

    height, width = latlong.shape[:2]
    _, _, band, _, _, dphi = latlong_pixel_moments(height, width)
    y = latlong.astype(np.float64) @ LUMINANCE
    return float((y.sum(axis=1) * band).sum() * dphi)


def _hours(value, where: str) -> float:
    if isinstance(value, bool):
        raise InputError(f"{where}: a capture time must be a number of hours, got {value!r}")
    if isinstance(value, str):
        m = _HHMM.match(value.strip())
        if m:
            hh, mm = int(m.group(1)), int(m.group(2))
            if mm >= 60:
                raise InputError(f"{where}: {value!r} is not a time (minutes must be 00-59)")
            value = hh + mm / 60.0
        else:
            try:
                value = float(value)
            except ValueError:
                raise InputError(f"{where}: {value!r} is not a time in hours (write 13.5 or 13:30)") from None
    try:
        h = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: a capture time must be a number of hours, got {value!r}") from None
    if not math.isfinite(h) or not 0.0 <= h <= 24.0:
        raise InputError(f"{where}: a capture time must be between 0 and 24 hours (local solar time), got {h}")
    return h


def read_times_file(path) -> list[tuple[str, float]]:
    """Read a times file (format in the module docstring): ``[(name, hours), ...]`` in file order.

    Raises :class:`FormatError` naming the file and line for malformed lines and
    :class:`InputError` for a missing file or an empty list.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such times file (one probe per line: `name hours`)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the times file ({exc})") from None
    entries = []
    for number, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0].strip()
        if not body:
            continue
        parts = body.rsplit(None, 1)
        if len(parts) != 2:
            raise FormatError(f"{path}, line {number}: expected `name hours`, got {line.strip()!r}")
        name, when = parts
        try:
            hours = _hours(when, f"{path}, line {number}")
        except InputError as exc:
            raise FormatError(str(exc)) from None
        entries.append((name.strip(), hours))
    if not entries:
        raise InputError(f"{path}: the times file lists no probes (one per line: `name hours`)")
    return entries


def _read_latlong(path: Path) -> np.ndarray:
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import read_probe

    image, layout = read_probe(path)
    return image if layout == "latlong" else convert_probe(image, layout, "latlong")


class TimeOfDay:
    """A day of light probes, interpolated by the hour with the sun moved along its path.

    Parameters
    ----------
    probes : sequence of (H, 2H, 3) float arrays
        Lat-long radiance probes (see DESIGN.md).  Probes of different sizes are resampled to the
        largest (after sun detection, so the suns are measured at their own resolution).
    times : sequence of float
        Capture time of each probe in hours (local solar time, 0–24); sorted here, no two equal.
    suns : sequence of (SunInfo or None), optional
        ``None`` (default): each probe's sun is detected and split off with
        :func:`relightviewer.diffuse.sun.split_sun` (``sun_options``).  A sequence: the probes are
        already sun-free remainders and these are their suns (e.g. ``probe sun --json`` output,
        or known solar positions).
    names : sequence of str, optional
        Labels for messages and the GUI (default ``"probe 0"`` ...).
    split : bool
        ``False``: no sun handling at all (a plain cross-fade of the full probes; for skies
        without a sun).
    sh_order : int
        Order of the cached SH projections (default 2: the renderer's nine coefficients).
    window : None or str
        SH window applied to the blended radiance coefficients for :attr:`LightingState.irradiance_sh`
        (default none: with the sun split off the remainder does not ring; ``"dering"`` is
        coefficient-dependent and is applied after blending, costing ~1 ms).
    sun_options : dict, optional
        Options of :func:`~relightviewer.diffuse.sun.detect_sun`.
    progress : callable, optional
        ``progress(fraction, message)`` while the probes are split and projected.

    Attributes
    ----------
    times : tuple of float
        Capture times, increasing.
    names : tuple of str
    suns : tuple of (SunInfo or None)
        Per probe, in :attr:`times` order.
    remainders : (N, H, 2H, 3) float32
        The sun-free probes.
    radiance_sh : (N, K, 3) float64
        Their SH projections.
    path : SolarPath or None
        The fitted sun path (``None``: great-circle interpolation).
    start, end : float
        The range of :meth:`at`.

    Examples
    --------
    >>> import numpy as np
    >>> day = TimeOfDay([np.ones((8, 16, 3), np.float32), np.full((8, 16, 3), 3.0, np.float32)], [9.0, 11.0])
    >>> state = day.at(10.0)
    >>> float(state.probe_latlong[0, 0, 0]), state.sun is None
    (2.0, True)
    """

    def __init__(
        self,
        probes: Sequence,
        times: Sequence,
        suns: Sequence | None = None,
        *,
        names: Sequence[str] | None = None,
        split: bool = True,
        sh_order: int = 2,
        window: str | None = None,
        sun_options: dict | None = None,
        progress: ProgressFn | None = None,
    ):
        probes = list(probes)
        times = list(times)
        n = len(probes)
        if n == 0:
            raise InputError("time of day needs at least one probe with a capture time")
        if len(times) != n:
            raise ShapeMismatchError(f"time of day: {n} probes but {len(times)} capture times")
        names = [f"probe {i}" for i in range(n)] if names is None else [str(s) for s in names]
        if len(names) != n:
            raise ShapeMismatchError(f"time of day: {n} probes but {len(names)} names")
        if suns is not None:
            suns = list(suns)
            if len(suns) != n:
                raise ShapeMismatchError(f"time of day: {n} probes but {len(suns)} suns")
            for name, s in zip(names, suns, strict=True):
                if s is not None and not isinstance(s, SunInfo):
                    raise InputError(f"{name}: suns must be SunInfo or None, got {type(s).__name__}")
        hours = [_hours(t, name) for name, t in zip(names, times, strict=True)]
        order = sorted(range(n), key=lambda i: hours[i])
        for i, j in zip(order, order[1:]):
            if hours[i] == hours[j]:
                raise InputError(f"time of day: {names[i]} and {names[j]} have the same capture time {hours[i]:g} h")
        arrays = [_as_latlong(probes[i], names[i]) for i in order]
        self.times = tuple(hours[i] for i in order)
        self.names = tuple(names[i] for i in order)
        self.window = window
        self.sh_order = int(sh_order)

        remainders, found = [], []
        for k, (name, arr) in enumerate(zip(self.names, arrays, strict=True)):
            report(progress, k / (n + 1), f"splitting the sun off {name}")
            if suns is not None:
                rest, sun = arr, suns[order[k]]
            elif split:
                rest, sun = split_sun(arr, **dict(sun_options or {}))
            else:
                rest, sun = arr, None
            remainders.append(rest)
            found.append(sun)
        size = max(r.shape[0] for r in remainders)
        if any(r.shape[0] != size for r in remainders):
            from relightviewer.probe.convert import convert_probe

            report(progress, n / (n + 1), f"resampling probes to {2 * size}x{size}")
            remainders = [r if r.shape[0] == size else convert_probe(r, "latlong", "latlong", size=size)
                          for r in remainders]
        self.remainders = np.stack(remainders).astype(np.float32, copy=False)
        self.suns = tuple(found)
        report(progress, n / (n + 1), "projecting onto spherical harmonics")
        self.radiance_sh = np.stack([sh_project(r, self.sh_order) for r in self.remainders])
        # "dering" depends on the coefficients (apply it after blending); every other window is fixed
        self._fixed_window = not (isinstance(window, str) and window.lower() == "dering")
        self._irradiance_sh = np.stack([sh_irradiance_coeffs(c, window) for c in self.radiance_sh]) \
            if self._fixed_window else None
        self._power = np.array([_luminous_power(r) for r in self.remainders])
        with_sun = [k for k, s in enumerate(self.suns) if s is not None]
        self.path = fit_solar_path(np.array([self.suns[k].direction for k in with_sun]).reshape(-1, 3),
                                   np.array([self.times[k] for k in with_sun])) if len(with_sun) >= 3 else None
        report(progress, 1.0, f"{n} probes, {len(with_sun)} with a sun")

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_scene(cls, scene, *, progress: ProgressFn | None = None, **options) -> TimeOfDay:
        """The probes of a scene that carry a ``"time"`` (docs/scene_format.md).

        ``scene`` is a scene folder, its ``scene.json``, or a loaded
        :class:`relightviewer.scene.Scene` (its :class:`~relightviewer.scene.ProbeSource` list).
        Probes without a time (an overcast sky) are left out.  ``options`` go to the constructor.
        """
        entries = []  # (name, hours, loader)
        if hasattr(scene, "probes") and not isinstance(scene, (str, Path)):
            where = getattr(scene, "name", "scene")
            for p in scene.probes:
                if p.time is not None:
                    entries.append((p.name, p.time, p))
        else:
            path = Path(scene)
            json_path = path / "scene.json" if path.is_dir() else path
            where = str(json_path)
            try:
                doc = json.loads(json_path.read_text(encoding="utf-8"))
            except FileNotFoundError:
                raise InputError(f"{json_path}: no such scene file") from None
            except (OSError, UnicodeDecodeError) as exc:
                raise InputError(f"{json_path}: cannot read ({exc})") from None
            except json.JSONDecodeError as exc:
                raise FormatError(f"{json_path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
            probes = doc.get("probes") if isinstance(doc, dict) else None
            if not isinstance(probes, list):
                raise FormatError(f"{json_path}: 'probes' must be a list")
            for i, spec in enumerate(probes):
                if not isinstance(spec, dict) or not isinstance(spec.get("file"), str):
                    raise FormatError(f"{json_path}: probe {i} must be an object with a 'file'")
                if spec.get("time") is None:
                    continue
                name = str(spec.get("name", Path(spec["file"]).stem))
                file = json_path.parent / spec["file"]
                if not file.is_file():
                    raise InputError(f"{json_path}: probe {name!r} file {spec['file']!r} not found ({file})")
                entries.append((name, _hours(spec["time"], f"{json_path}: probe {name!r}"), file))
        if not entries:
            raise InputError(f"{where}: no probe has a \"time\", so there is no time of day to interpolate")
        images = []
        for k, (name, _, src) in enumerate(entries):
            report(progress, 0.5 * k / len(entries), f"reading {name}")
            if isinstance(src, Path):
                images.append(_read_latlong(src))
            else:
                image, layout = src.load()
                images.append(_scene_probe_latlong(image, layout, name))
        return cls(images, [e[1] for e in entries], names=[e[0] for e in entries],
                   progress=sub_range(progress, 0.5, 1.0), **options)

    @classmethod
    def from_folder(cls, folder, times_file=None, *, progress: ProgressFn | None = None, **options) -> TimeOfDay:
        """A user's folder of probes plus a times file (``name hours`` per line, see :func:`read_times_file`).

        ``times_file`` defaults to ``folder/times.txt``; names in it are relative to ``folder``.
        ``options`` go to the constructor.
        """
        folder = Path(folder)
        if not folder.is_dir():
            raise InputError(f"{folder}: not a folder of probes")
        tpath = folder / DEFAULT_TIMES_FILE if times_file is None else Path(times_file)
        if times_file is None and not tpath.is_file():
            raise InputError(f"{folder}: no {DEFAULT_TIMES_FILE} here; write one (a line `name hours` per probe, "
                             "e.g. `sky_0900.hdr 9.0`) or name the times file")
        entries = read_times_file(tpath)
        images = []
        for k, (name, _) in enumerate(entries):
            file = folder / name
            if not file.is_file():
                raise InputError(f"{tpath}: probe {name!r} not found in {folder}")
            report(progress, 0.5 * k / len(entries), f"reading {name}")
            images.append(_read_latlong(file))
        return cls(images, [e[1] for e in entries], names=[e[0] for e in entries],
                   progress=sub_range(progress, 0.5, 1.0), **options)

    # ------------------------------------------------------------------ queries

    @property
    def start(self) -> float:
        return self.times[0]

    @property
    def end(self) -> float:
        return self.times[-1]

    def __len__(self) -> int:
        return len(self.times)

    def bracket(self, hour: float, *, clamp: bool = False) -> tuple[int, int, float, float]:
        """``(lower, upper, weight, hour)`` for ``hour`` (clamped into range when ``clamp``)."""
        try:
            h = float(hour)
        except (TypeError, ValueError):
            raise InputError(f"time of day: the hour must be a number, got {hour!r}") from None
        if not math.isfinite(h):
            raise InputError(f"time of day: the hour must be finite, got {h}")
        if h < self.start or h > self.end:
            if not clamp:
                listed = ", ".join(f"{t:g}" for t in self.times)
                raise InputError(
                    f"time of day: {h:g} h is outside the captured range {self.start:g}-{self.end:g} h "
                    f"(probes at {listed} h); pick an hour inside it, or pass clamp=True to hold the nearest probe"
                )
            h = min(max(h, self.start), self.end)
        j = int(np.searchsorted(self.times, h, side="right"))
        if j >= len(self.times):
            return len(self.times) - 1, len(self.times) - 1, 0.0, h
        i = j - 1
        w = (h - self.times[i]) / (self.times[j] - self.times[i])
        if w == 0.0:
            return i, i, 0.0, h
        return i, j, w, h

    def at(self, hour: float, *, clamp: bool = False) -> LightingState:
        """The lighting at ``hour`` (local solar time): remainder, its SH irradiance and the sun.

        Cheap (tens of microseconds; the remainder probe is blended lazily on first access).
        An hour outside ``[start, end]`` raises :class:`InputError` unless ``clamp`` is true, in
        which case the first/last probe is held.
        """
        i, j, w, h = self.bracket(hour, clamp=clamp)
        rad = self.radiance_sh[i] if i == j else (1.0 - w) * self.radiance_sh[i] + w * self.radiance_sh[j]
        if self._irradiance_sh is not None:
            irr = self._irradiance_sh[i] if i == j else (1.0 - w) * self._irradiance_sh[i] + w * self._irradiance_sh[j]
        else:
            irr = sh_irradiance_coeffs(rad, self.window)
        power = float(self._power[i] if i == j else (1.0 - w) * self._power[i] + w * self._power[j])
        if i == j:
            sun = self.suns[i]
        else:
            sun = interpolate_sun(self.suns[i], self.suns[j], w, path=self.path,
                                  hours=self.times[j] - self.times[i], remainder_power=power)
        return LightingState(h, i, j, w, rad, irr.astype(np.float32), sun, self.remainders)

    def __repr__(self) -> str:
        suns = sum(s is not None for s in self.suns)
        path = "solar path" if self.path is not None else "great circle"
        return (f"TimeOfDay({len(self)} probes {self.start:g}-{self.end:g} h, {suns} with a sun, {path}, "
                f"{self.remainders.shape[2]}x{self.remainders.shape[1]})")


def _scene_probe_latlong(image, layout, name: str) -> np.ndarray:
    from relightviewer.probe.convert import convert_probe
    from relightviewer.probe.io import detect_layout

    arr = np.asarray(image)
    if arr.ndim == 4:
        return convert_probe(arr, "cube", "latlong")
    layout = layout or detect_layout(arr.shape, None, name)
    return arr if layout == "latlong" else convert_probe(arr, layout, "latlong")
