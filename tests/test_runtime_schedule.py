"""Gallery hours: open/closed and the next change, past midnight, across day ranges and zones."""
from __future__ import annotations

import datetime as dt
from zoneinfo import ZoneInfo

from installation.runtime.config import parse_config
from installation.runtime.schedule import GallerySchedule


def schedule(hours: str, extra: str = "", clock=None) -> GallerySchedule:
    config = parse_config(f"[schedule]\nhours = [{hours}]\n{extra}", "g.toml")
    return GallerySchedule.from_config(config.schedule, clock=clock)


def at(text: str) -> dt.datetime:  # 2024-06-03 is a Monday
    return dt.datetime.fromisoformat(text)


def test_no_hours_is_always_open():
    s = GallerySchedule.from_config(parse_config("", "g").schedule)
    assert s.always_open and s.is_open(at("2024-06-03 03:00"))
    assert s.next_change(at("2024-06-03 03:00")) is None
    assert s.closed_image is None


def test_weekday_hours_and_the_weekend_gap():
    s = schedule("{days = 'mon-fri', open = '10:00', close = '18:00'}")
    assert not s.is_open(at("2024-06-03 09:59"))
    assert s.next_change(at("2024-06-03 09:59")) == at("2024-06-03 10:00")
    assert s.is_open(at("2024-06-03 10:00")) and s.is_open(at("2024-06-03 17:59:59"))
    assert not s.is_open(at("2024-06-03 18:00"))  # close is exclusive
    assert s.next_change(at("2024-06-03 12:00")) == at("2024-06-03 18:00")
    assert not s.is_open(at("2024-06-08 12:00"))  # Saturday
    assert s.next_change(at("2024-06-07 18:00")) == at("2024-06-10 10:00")  # Friday -> Monday


def test_closing_past_midnight_belongs_to_the_opening_day():
    s = schedule("{days = 'fri', open = '20:00', close = '02:00'}")
    assert s.is_open(at("2024-06-07 23:00"))  # Friday night
    assert s.is_open(at("2024-06-08 01:59"))  # Saturday early morning, still Friday's opening
    assert not s.is_open(at("2024-06-08 02:00"))
    assert not s.is_open(at("2024-06-07 01:00"))  # Thursday's night: not open
    assert s.next_change(at("2024-06-07 21:00")) == at("2024-06-08 02:00")
    assert s.next_change(at("2024-06-08 02:00")) == at("2024-06-14 20:00")


def test_midnight_close_and_wrapping_day_ranges():
    s = schedule("{days = 'sat-mon', open = '18:00', close = '00:00'}")
    assert s.is_open(at("2024-06-09 23:59"))  # Sunday
    assert s.next_change(at("2024-06-09 23:00")) == at("2024-06-10 00:00")
    assert s.is_open(at("2024-06-10 19:00")) and not s.is_open(at("2024-06-11 19:00"))  # Mon, Tue


def test_adjoining_and_overlapping_openings_merge():
    s = schedule("{days = 'daily', open = '10:00', close = '14:00'}, "
                 "{days = 'daily', open = '14:00', close = '18:00'}, "
                 "{days = 'sat,sun', open = '12:00', close = '20:00'}")
    assert s.next_change(at("2024-06-03 11:00")) == at("2024-06-03 18:00")  # not 14:00
    assert s.next_change(at("2024-06-08 11:00")) == at("2024-06-08 20:00")


def test_hours_that_join_up_never_change():
    s = schedule("{days = 'daily', open = '08:00', close = '20:00'}, "
                 "{days = 'daily', open = '20:00', close = '08:00'}")
    assert s.is_open(at("2024-06-05 03:00")) and s.next_change(at("2024-06-05 03:00")) is None


def test_zone_conversion_and_answers_in_the_callers_form():
    s = schedule("{days = 'daily', open = '10:00', close = '18:00'}",
                 "timezone = 'America/New_York'")
    noon_utc = dt.datetime(2024, 6, 3, 12, 0, tzinfo=dt.timezone.utc)  # 08:00 in New York
    assert not s.is_open(noon_utc)
    change = s.next_change(noon_utc)
    assert change == dt.datetime(2024, 6, 3, 14, 0, tzinfo=dt.timezone.utc)
    assert change.tzinfo == ZoneInfo("America/New_York")
    assert s.is_open(at("2024-06-03 12:00"))  # naive: wall time in the schedule's zone


def test_the_injected_clock_is_used_without_an_argument():
    now = [at("2024-06-03 09:00")]
    s = schedule("{days = 'mon', open = '10:00', close = '11:00'}", "closed = 'closed.png'",
                 clock=lambda: now[0])
    assert not s.is_open() and s.next_change() == at("2024-06-03 10:00")
    now[0] = at("2024-06-03 10:30")
    assert s.is_open() and s.next_change() == at("2024-06-03 11:00")
    assert s.closed_image.name == "closed.png"
