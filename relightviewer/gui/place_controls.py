"""The time-of-day slider by clock time at a place (GL-free logic of :mod:`.place_panel`).

:class:`PlaceControls` belongs to the :class:`~relightviewer.gui.lighting_controls.LightingControls`
(``state.lighting.place``).  Off (the default), the slider runs in the probes' local solar time
as before.  On, the user chooses a :class:`~relightviewer.lighting.clock.Place` (latitude,
longitude, UTC offset, date, north; the default scene's place to start with) and the slider runs
in that place's clock time: each step turns the clock time into the apparent solar time with
NREL SPA, lights with the day of probes at that solar hour and puts the sun where SPA says
(:func:`relightviewer.lighting.clock.state_at_clock`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from relightviewer.errors import InputError
from relightviewer.lighting.clock import DEFAULT_PLACE, Place, format_clock, parse_clock, state_at_clock

if TYPE_CHECKING:
    from relightviewer.gui.jobs import Job
    from relightviewer.gui.lighting_controls import LightingControls

__all__ = ["PlaceControls"]


class PlaceControls:
    """Clock time at a place for one :class:`~relightviewer.gui.lighting_controls.LightingControls`."""

    def __init__(self, lighting: LightingControls) -> None:
        self.lighting = lighting
        #: the place the slider runs at (None: local solar time) and the last one chosen
        self.place: Place | None = None
        self.chosen: Place = DEFAULT_PLACE
        #: the clock time asked for (hours) and what the last step showed (clock, solar, SPA sun)
        self.clock: float | None = None
        self.info: dict | None = None

    @property
    def active(self) -> bool:
        return self.place is not None

    def use(self, on: bool) -> Job | None:
        """Run the slider in clock time at :attr:`chosen` (``on``) or in solar time again; the hour
        shown stays the same moment of the day."""
        if bool(on) == self.active:
            return None
        solar = self.lighting.hour
        self.place = self.chosen if on else None
        self.info = None
        if on:
            self.clock = None if solar is None else self._clamp(self.chosen.clock_hour(solar))
            return None if self.clock is None else self.set_clock(self.clock)
        self.clock = None
        return None if solar is None else self.lighting.set_hour(solar)

    def set_place(self, **changes) -> Job | None:
        """Change the place (``latitude=``, ``longitude=``, ``utc_offset=``, ``date=``, ``north=``);
        the clock time shown is kept and lit again at the new place."""
        place = self.chosen.replace(**changes)  # checked: InputError with one line
        self.chosen = place
        if not self.active:
            return None
        self.place = place
        return None if self.clock is None else self.set_clock(self.clock)

    def clock_range(self) -> tuple[float, float] | None:
        """The clock times of the day's first and last probe at the place (the slider's range)."""
        span = self.lighting.time_range()
        if span is None or self.place is None:
            return None
        lo, hi = (min(max(self.place.clock_hour(s), 0.0), 24.0) for s in span)
        return lo, hi

    def _clamp(self, clock: float) -> float:
        span = self.clock_range()
        return clock if span is None else min(max(clock, span[0]), span[1])

    def set_clock(self, clock) -> Job | None:
        """Light with the day at clock time ``clock`` (hours or ``"HH:MM"``) at the place: the
        probes at its apparent solar time, the sun at SPA's position.  Like
        :meth:`~relightviewer.gui.lighting_controls.LightingControls.set_hour`, the day is prepared
        in a background job on first use (returned)."""
        if self.place is None:
            raise InputError("choose a place first (clock time at a place)")
        if self.lighting.time_range() is None:
            raise InputError("this scene has no probes with capture times (\"time\" in scene.json)")
        self.clock = self._clamp(parse_clock(clock))
        return self.lighting.set_hour(self.place.solar_hour(self.clock))

    def show(self, solar_hour: float):
        """Light the session with the day at the clock time asked for (``solar_hour``: the one the
        slider's clock time maps to); returns the state (called by ``LightingControls``)."""
        session = self.lighting.session
        clock = self.clock if self.clock is not None else self.place.clock_hour(solar_hour)
        state, self.info = state_at_clock(session.day, self.place, clock)
        return session.set_state(state)

    def line(self, text: str) -> str:
        """The panel's line for the hour shown: the clock and solar times and SPA's sun first."""
        if not self.active or self.info is None:
            return text
        i = self.info
        return (f"{format_clock(i['clock'])} at {self.place.describe()} = solar {format_clock(i['solar'])}; "
                f"SPA sun azimuth {i['azimuth']:.0f} deg, elevation {i['elevation']:.1f} deg; {text}")  # fmt: skip

    def snapshot(self) -> dict[str, Any]:
        p = self.place
        return {"active": self.active, "clock": self.clock, "info": self.info,
                "place": None if p is None else {"latitude": p.latitude, "longitude": p.longitude,
                                                 "utc_offset": p.utc_offset, "date": p.date.isoformat(),
                                                 "north": p.north}}  # fmt: skip
