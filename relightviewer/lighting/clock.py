"""The time of day by clock time at a place: NREL SPA's sun over a day of probes.

A day of probes (:class:`~relightviewer.lighting.TimeOfDay`) is labelled in *local solar time*
(the scene's ``"time"``).  A :class:`Place` — latitude, longitude, UTC offset, date and the
compass bearing of the probes' −Z axis — turns a wall-clock time ``HH:MM`` into

* the apparent solar time there, from SPA's local hour angle ``H′`` (``12 + H′/15`` hours: the
  longitude, the UTC offset and the equation of time, to SPA's accuracy): the probes are
  interpolated at that solar hour (:meth:`TimeOfDay.at`, held at the first/last probe outside
  their range);
* the sun's direction, from SPA's topocentric azimuth and refracted elevation
  (:func:`relightviewer.synth.solar.sun_direction`, world frame of DESIGN.md turned by
  ``north``): the day's one sun is placed there, keeping its interpolated power and size.  With
  the sun below the horizon there is no sun (the remainder sky only).

The default place is the default scene's: 36.99° N, 122.06° W (College 8, Santa Cruz), the
day of its probes (21 March, :data:`relightviewer.synth.sky.DEFAULT_DAY`), on the standard time
of its meridian (UTC−8).  A place given without a UTC offset takes its meridian's standard time,
``round(longitude / 15)`` hours.

References
----------
I. Reda and A. Andreas, "Solar position algorithm for solar radiation applications", Solar
Energy 76(5), 2004 (:mod:`relightviewer.synth.solar`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from datetime import date, datetime, timedelta, timezone

import numpy as np

from relightviewer.errors import InputError

__all__ = ["Place", "DEFAULT_PLACE", "state_at_clock", "parse_clock", "format_clock", "parse_date"]

_DEFAULT_DATE = date(2026, 3, 21)  # day 80, the default scene's probes (synth.sky.DEFAULT_DAY)


def parse_clock(text) -> float:
    """``"14:30"``, ``"14:30:15"`` or decimal hours ``"14.5"`` → hours in ``[0, 24]``."""
    s = str(text).strip()
    try:
        if ":" in s:
            parts = [float(p) for p in s.split(":")]
            if len(parts) > 3 or any(p < 0 for p in parts[1:]) or any(p >= 60 for p in parts[1:]):
                raise ValueError
            hours = parts[0] + sum(p / 60.0**k for k, p in enumerate(parts[1:], 1))
        else:
            hours = float(s)
    except ValueError:
        raise InputError(f"clock time {text!r} is not HH:MM (e.g. 14:30) or decimal hours") from None
    if not (math.isfinite(hours) and 0.0 <= hours <= 24.0):
        raise InputError(f"clock time {text!r} is outside 00:00 ... 24:00")
    return hours


def format_clock(hours: float) -> str:
    """Hours as ``HH:MM`` (rounded to the minute)."""
    minutes = int(round(float(hours) * 60.0))
    return f"{minutes // 60:02d}:{minutes % 60:02d}"


def parse_date(text) -> date:
    """``YYYY-MM-DD`` → a :class:`datetime.date`."""
    if isinstance(text, date):
        return text
    try:
        return date.fromisoformat(str(text).strip())
    except ValueError:
        raise InputError(f"date {text!r} is not YYYY-MM-DD (e.g. 2026-06-21)") from None


def _number(value, name: str, lo: float, hi: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise InputError(f"{name} must be between {lo:g} and {hi:g}, got {value!r}")
    return v


@dataclass(frozen=True)
class Place:
    """Where and on which day the clock runs (checked: :class:`InputError` with one line).

    Attributes
    ----------
    latitude, longitude : float
        Degrees, north and east positive.
    utc_offset : float or None
        Hours of the local clock ahead of UTC (``-7`` for PDT); None: the standard time of the
        longitude's meridian, ``round(longitude / 15)``.
    date : datetime.date or str
        The day (``YYYY-MM-DD``).
    north : float
        Compass bearing (degrees clockwise from true north) of the probes' −Z axis, the default view.
    elevation : float
        Metres above sea level (SPA's parallax; tiny).
    """

    latitude: float = 36.99
    longitude: float = -122.06
    utc_offset: float | None = None
    date: date = _DEFAULT_DATE
    north: float = 0.0
    elevation: float = 0.0

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "latitude", _number(self.latitude, "latitude", -90.0, 90.0))
        set_(self, "longitude", _number(self.longitude, "longitude", -180.0, 180.0))
        offset = round(self.longitude / 15.0) if self.utc_offset is None else self.utc_offset
        set_(self, "utc_offset", _number(offset, "UTC offset (hours)", -14.0, 14.0))
        set_(self, "date", parse_date(self.date))
        set_(self, "north", _number(self.north, "north bearing", -360.0, 360.0))
        set_(self, "elevation", _number(self.elevation, "elevation (m)", -500.0, 9000.0))

    def replace(self, **changes) -> Place:
        """A copy with ``changes`` (checked again)."""
        return dataclasses.replace(self, **changes)

    def when(self, clock_hours: float) -> datetime:
        """The aware date-time of ``clock_hours`` on :attr:`date` at this place's UTC offset."""
        tz = timezone(timedelta(hours=self.utc_offset))
        return datetime(self.date.year, self.date.month, self.date.day, tzinfo=tz) + timedelta(hours=float(clock_hours))

    def _spa(self, clock_hours):
        from relightviewer.synth.solar import solar_position

        return solar_position(self.when(clock_hours), self.latitude, self.longitude, self.elevation)

    def solar_hour(self, clock_hours: float) -> float:
        """Apparent (true) solar time at ``clock_hours``: ``12 + H′/15`` with SPA's local hour angle."""
        h = float(self._spa(clock_hours).hour_angle)
        h = h - 360.0 if h > 180.0 else h
        return 12.0 + h / 15.0

    def clock_hour(self, solar_hours: float) -> float:
        """The clock time whose apparent solar time is ``solar_hours`` (the inverse of
        :meth:`solar_hour`; the offset between them changes by seconds within a day)."""
        clock = float(solar_hours)
        for _ in range(3):
            clock += float(solar_hours) - self.solar_hour(clock)
        return clock

    def sun(self, clock_hours: float) -> tuple[np.ndarray, float, float]:
        """``(direction, azimuth, elevation)``: SPA's sun at ``clock_hours`` (degrees; the unit
        direction in the probes' frame, north turned by :attr:`north`)."""
        from relightviewer.synth.solar import azimuth_elevation_to_direction

        p = self._spa(clock_hours)
        az, el = float(p.azimuth), float(p.elevation)
        return azimuth_elevation_to_direction(az, el, self.north), az, el

    def describe(self) -> str:
        ns = "N" if self.latitude >= 0 else "S"
        ew = "E" if self.longitude >= 0 else "W"
        sign = "+" if self.utc_offset >= 0 else "-"
        off = abs(self.utc_offset)
        return (f"{abs(self.latitude):.2f}° {ns} {abs(self.longitude):.2f}° {ew}, {self.date.isoformat()}, "
                f"UTC{sign}{int(off):02d}:{int(round(off % 1 * 60)):02d}")  # fmt: skip


#: The default scene's place and day.
DEFAULT_PLACE = Place()


def state_at_clock(day, place: Place, clock_hours: float):
    """The lighting of ``day`` (a :class:`~relightviewer.lighting.TimeOfDay`, or anything with its
    ``at(hour, clamp=)``) at wall-clock ``clock_hours`` at ``place``.

    Returns ``(state, info)``: the :class:`~relightviewer.lighting.LightingState` at the solar
    hour (clamped to the day), its sun placed at SPA's direction (None below the horizon), and a
    dict ``{"clock", "solar", "azimuth", "elevation"}`` (hours, degrees).
    """
    clock = _number(clock_hours, "clock time (hours)", 0.0, 24.0)
    solar = place.solar_hour(clock)
    state = day.at(solar, clamp=True)
    direction, azimuth, elevation = place.sun(clock)
    if state.sun is not None:
        state.sun = dataclasses.replace(state.sun, direction=direction) if elevation > 0.0 else None
    return state, {"clock": clock, "solar": solar, "azimuth": azimuth, "elevation": elevation}
