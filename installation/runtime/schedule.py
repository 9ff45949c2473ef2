"""Gallery hours: is the installation open now, and when does that change?

The runtime asks :meth:`GallerySchedule.is_open` every few seconds and sleeps until
:meth:`GallerySchedule.next_change`, so both must agree, including for hours that close past
midnight (open 20:00, close 02:00 belongs to the day it opened) and day ranges that wrap
("fri-mon"). All arithmetic is on the wall clock of the configured zone, as a gallery's opening
hours are: a naive datetime is read as wall time there, an aware one is converted to it first,
and the answer comes back in the same form. On a daylight-saving change an opening hour that
does not exist that night (02:30 when clocks jump 02:00 -> 03:00) is taken as written.
"""
from __future__ import annotations

import datetime as dt
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from zoneinfo import ZoneInfo

from installation.runtime.config import ScheduleSection

Clock = Callable[[], dt.datetime]
_ENDLESS = dt.datetime.max  # the end of an opening that never closes


@dataclass(frozen=True)
class Opening:
    """One opening: on each of ``days`` (0 = Monday) from ``start``, for ``length``."""

    days: frozenset[int]
    start: dt.time
    length: dt.timedelta

    def spans(self, first: dt.date, count: int) -> list[tuple[dt.datetime, dt.datetime]]:
        """The (open, close) wall times of the openings that begin on ``count`` days from
        ``first``."""
        out = []
        for k in range(count):
            day = first + dt.timedelta(days=k)
            if day.weekday() in self.days:
                begin = dt.datetime.combine(day, self.start)
                out.append((begin, begin + self.length))
        return out


class GallerySchedule:
    """Opening hours from the [schedule] section; no hours means always open.

    ``clock`` (default: now in the schedule's zone) is what ``is_open()`` and ``next_change()``
    use when called without a time, so tests and the accelerated soak can drive the day.
    """

    def __init__(self, openings: list[Opening], *, zone: ZoneInfo | None = None,
                 closed_image: Path | None = None, clock: Clock | None = None):
        self.openings = openings
        self.zone = zone
        self.closed_image = closed_image  # None: black while closed
        self._clock = clock or (lambda: dt.datetime.now(self.zone).replace(tzinfo=None)
                                if self.zone else dt.datetime.now())

    @classmethod
    def from_config(cls, section: ScheduleSection, *,
                    clock: Clock | None = None) -> "GallerySchedule":
        openings = []
        for hours in section.hours:
            start = dt.datetime.combine(dt.date.min, hours.open)
            end = dt.datetime.combine(dt.date.min, hours.close)
            if end <= start:  # closes the next day
                end += dt.timedelta(days=1)
            openings.append(Opening(frozenset(hours.days), hours.open, end - start))
        return cls(openings, zone=section.zone, closed_image=section.closed_image, clock=clock)

    @property
    def always_open(self) -> bool:
        return not self.openings

    def is_open(self, when: dt.datetime | None = None) -> bool:
        if self.always_open:
            return True
        wall = self._wall(when)
        return any(begin <= wall < end for begin, end in self._merged(wall.date()))

    def next_change(self, when: dt.datetime | None = None) -> dt.datetime | None:
        """The first moment after ``when`` at which :meth:`is_open` flips; None if it never does
        (always open, or hours that join up into one endless opening)."""
        if self.always_open:
            return None
        wall = self._wall(when)
        for begin, end in self._merged(wall.date()):
            if wall < begin:
                return self._back(begin, when)
            if wall < end:
                return None if end == _ENDLESS else self._back(end, when)
        return None

    def _wall(self, when: dt.datetime | None) -> dt.datetime:
        if when is None:
            when = self._clock()
        if when.tzinfo is not None:
            when = when.astimezone(self.zone).replace(tzinfo=None)
        return when

    def _back(self, wall: dt.datetime, like: dt.datetime | None) -> dt.datetime:
        """A wall time in the form the caller used: naive, or aware in the schedule's zone."""
        if like is None:
            like = self._clock()
        if like.tzinfo is None:
            return wall
        return wall.replace(tzinfo=self.zone) if self.zone else wall.astimezone()

    def _merged(self, day: dt.date) -> list[tuple[dt.datetime, dt.datetime]]:
        """Openings that start from the day before ``day`` to a week after it, overlapping ones
        joined. An opening that still runs at the end of that window is open-ended (it joins up
        all week: the schedule never closes once it is in it)."""
        first = day - dt.timedelta(days=1)
        spans = sorted(s for o in self.openings for s in o.spans(first, 9))
        merged: list[list[dt.datetime]] = []
        for begin, end in spans:
            if merged and begin <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], end)
            else:
                merged.append([begin, end])
        horizon = dt.datetime.combine(first + dt.timedelta(days=9), dt.time())
        return [(b, _ENDLESS if e >= horizon else e) for b, e in merged]

