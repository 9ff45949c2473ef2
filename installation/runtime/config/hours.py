"""Opening hours: the days and clock times a technician writes in [schedule].

Apart from the other sections because reading them is a small language of its own (``"mon-fri"``,
``"fri-mon"`` wrapping the week, ``"10:00"`` or a TOML local time, a close at or before the open
meaning the next day); :mod:`installation.runtime.schedule` applies what it reads.
"""
from __future__ import annotations

import datetime as dt
import re
import zoneinfo
from pathlib import Path
from typing import Any

from pydantic import Field, field_validator, model_validator

from installation.runtime.config.values import Section, keyed_error, show_value, toml_value

DAYS = ("mon", "tue", "wed", "thu", "fri", "sat", "sun")


def parse_days(text: str) -> tuple[int, ...]:
    """``"mon-fri"``, ``"sat,sun"``, ``"daily"``, ``"fri-mon"`` (wraps) -> weekdays, 0 = Monday."""
    if text.strip().lower() == "daily":
        return tuple(range(7))
    days: set[int] = set()
    for part in text.lower().split(","):
        ends = [e.strip()[:3] for e in part.split("-")]
        if len(ends) > 2 or any(e not in DAYS for e in ends):
            raise ValueError(f"cannot read {toml_value(text)} as days; write e.g. \"mon-fri\", "
                             "\"sat,sun\" or \"daily\"")
        first, last = DAYS.index(ends[0]), DAYS.index(ends[-1])
        days.update((first + k) % 7 for k in range((last - first) % 7 + 1))
    return tuple(sorted(days))


def _clock_time(value: Any) -> dt.time:
    if isinstance(value, dt.time):  # a TOML local time, 10:00:00
        return value
    if isinstance(value, str) and re.fullmatch(r"\d{1,2}:\d{2}", value):
        hours, minutes = map(int, value.split(":"))
        if hours < 24 and minutes < 60:
            return dt.time(hours, minutes)
    raise ValueError(f"must be a time of day like \"10:00\" (24-hour clock), "
                     f"not {show_value(value)}")


class Hours(Section):
    days: tuple[int, ...]  # weekdays, 0 = Monday (written "mon-fri", "sat,sun", "daily")
    open: dt.time
    close: dt.time  # at or before ``open``: closes the next day (open 20:00, close 02:00)

    @field_validator("days", mode="before")
    @classmethod
    def _days(cls, value: Any) -> Any:
        if not isinstance(value, str):
            raise ValueError(f"must be a string like \"mon-fri\", not {show_value(value)}")
        return parse_days(value)

    @field_validator("open", "close", mode="before")
    @classmethod
    def _times(cls, value: Any) -> dt.time:
        return _clock_time(value)

    @model_validator(mode="after")
    def _not_empty(self) -> "Hours":
        if self.open == self.close:
            raise keyed_error("close", "equals open; for a 24-hour day write open = \"00:00\" and "
                              "close = \"23:59\", or leave hours out (always open)")
        return self


class ScheduleSection(Section):
    hours: list[Hours] = []  # empty: always open
    closed: str = Field("black", min_length=1)  # "black" or a still image shown while closed
    timezone: str | None = None  # IANA name, e.g. "Europe/Berlin"; None: the machine's local time

    @field_validator("timezone")
    @classmethod
    def _zone(cls, value: str | None) -> str | None:
        if value is not None:
            try:
                zoneinfo.ZoneInfo(value)
            except (zoneinfo.ZoneInfoNotFoundError, ValueError):
                raise ValueError(f"unknown time zone {toml_value(value)}; use an IANA name like "
                                 "\"Europe/Berlin\" (see `timedatectl list-timezones`)") from None
        return value

    @property
    def closed_image(self) -> Path | None:
        return None if self.closed == "black" else Path(self.closed).expanduser()

    @property
    def zone(self) -> zoneinfo.ZoneInfo | None:
        return zoneinfo.ZoneInfo(self.timezone) if self.timezone else None
