"""Recorded report streams (JSON Lines) and a report player that stands in for a hidapi device.

Format, one JSON object per line::

    {"descriptor": "05010905...", "vendor_id": 1356, "product_id": 1476, "product": "..."}
    {"t": 0.004, "report": "01807f..."}
    ...

``t`` is seconds since the start of the recording, ``report`` the bytes exactly as hidapi's
``read()`` returned them (report id first for a numbered descriptor). Each line is flushed as it
is written, so a recording cut short by a crash or Ctrl-C is still readable.

The player replaces the hidapi *device object*, nothing higher: the controller input opens it,
reads its descriptor and reads reports from it exactly as from hardware, so a replay exercises
the same decoding, normalising and hot-plug code. Time comes from an injectable clock, so the
offline renderer can map output frame t to recording time t / fps.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

from installation.controllers.descriptor import DescriptorError
from installation.controllers.hidapi import DeviceInfo
from installation.controllers.parser import parse_descriptor
from installation.errors import UserError
from installation.files import JsonLines, read_bounded

Clock = Callable[[], float]


class RecordingError(UserError):
    """A recording file that is not in the controller JSON Lines format."""


@dataclass
class Recording:
    descriptor: bytes
    vendor_id: int = 0
    product_id: int = 0
    product: str = ""
    reports: list[tuple[float, bytes]] = field(default_factory=list)

    @property
    def duration(self) -> float:
        return self.reports[-1][0] if self.reports else 0.0

    def save(self, path: str | Path) -> None:
        with RecordingWriter(path, self.descriptor, vendor_id=self.vendor_id,
                             product_id=self.product_id, product=self.product) as w:
            for t, report in self.reports:
                w.write(t, report)

    @classmethod
    def load(cls, path: str | Path) -> "Recording":
        path = Path(path)
        try:
            lines = read_bounded(path).splitlines()
        except OSError as exc:
            raise RecordingError(f"{path}: cannot read controller recording: {exc}") from exc
        except UnicodeDecodeError as exc:  # a binary file, or another format's
            line = exc.object[:exc.start].count(b"\n") + 1
            raise RecordingError(f"{path}:{line}: not a controller recording (not UTF-8 text: "
                                 f"byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
                                 "record it with 'installation controllers --record'") from None
        n = 1
        try:
            head = json.loads(lines[0]) if lines else None
            if not isinstance(head, dict) or "descriptor" not in head:
                raise RecordingError(f"{path}:1: the first line must hold the report descriptor "
                                     "({\"descriptor\": HEX, ...})")
            rec = cls(bytes.fromhex(head["descriptor"]), int(head.get("vendor_id", 0)),
                      int(head.get("product_id", 0)), str(head.get("product", "")))
            try:  # refused here, naming the file, rather than later by the controller input
                parsed = parse_descriptor(rec.descriptor)
            except DescriptorError as exc:
                raise RecordingError(f"{path}:1: the report descriptor is refused: {exc}; "
                                     "record the controller again") from None
            last = float("-inf")
            for n, line in enumerate(lines[1:], start=2):
                if not line.strip():
                    continue
                obj = json.loads(line)
                t = float(obj["t"])
                if not math.isfinite(t) or t < last:
                    why = "goes backwards" if t < last else "is not a finite number"
                    raise RecordingError(f"{path}:{n}: time {t} {why}; t is the seconds since "
                                         "the recording began, never decreasing")
                last = t
                rec.reports.append((t, bytes.fromhex(obj["report"])))
        except RecordingError:
            raise
        except (ValueError, KeyError, TypeError, OverflowError, RecursionError) as exc:
            what = (f"no {exc} key" if isinstance(exc, KeyError) else
                    f"{exc.msg.removesuffix(' at')} at column {exc.colno}"
                    if isinstance(exc, json.JSONDecodeError) else str(exc))
            raise RecordingError(f"{path}:{n}: not a controller recording line ({what}); see "
                                 "the format in the README (Controller specs)") from exc
        if not parsed.input_reports:  # an empty one ("descriptor": ""): it steered nothing
            raise RecordingError(f"{path}:1: the report descriptor declares no input report, "
                                 "so nothing in the recording can steer; record the "
                                 "controller again")
        return rec


class RecordingWriter:
    """Writes a recording line by line, for ``installation controllers --record``: whole when
    closed, nothing left by a failed write, Ctrl-C keeps it (:class:`installation.files.
    JsonLines`)."""

    def __init__(self, path: str | Path, descriptor: bytes, *, vendor_id: int = 0,
                 product_id: int = 0, product: str = "") -> None:
        self.path = Path(path)
        self._lines = JsonLines(self.path)
        self.count = 0
        self._lines.write({"descriptor": bytes(descriptor).hex(), "vendor_id": vendor_id,
                           "product_id": product_id, "product": product})

    def write(self, t: float, report: bytes | Sequence[int]) -> None:
        self._lines.write({"t": round(float(t), 6), "report": bytes(report).hex()})
        self.count += 1

    def close(self) -> None:
        self._lines.close()

    def __enter__(self) -> "RecordingWriter":
        return self

    def __exit__(self, *exc) -> None:
        self._lines.__exit__(*exc)


class RealTimeClock:
    """Seconds since construction (monotonic): plays a recording at its own pace."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def __call__(self) -> float:
        return time.monotonic() - self._t0


class ManualClock:
    """A clock that moves only when told: for tests and for offline rendering."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = float(t)

    def __call__(self) -> float:
        return self.t

    def set(self, t: float) -> None:
        self.t = float(t)

    def advance(self, dt: float) -> None:
        self.t += float(dt)


class ReportPlayer:
    """A hidapi ``device`` look-alike that plays a recording at the times in it.

    Opened at clock time ``t0`` it delivers the reports with ``t0 <= t <= clock()``, one per
    ``read()``, like a device's input queue (reports from before it was opened never arrive).
    While ``unplugged(clock())`` is true every call raises ``OSError``, as hidapi does after an
    unplug. With ``loop`` the recording repeats (for an unattended run on a replay).
    """

    def __init__(self, recording: Recording, clock: Clock, *,
                 unplugged: Callable[[float], bool] = lambda t: False,
                 sleep: Callable[[float], None] = time.sleep, loop: bool = False) -> None:
        self.recording = recording
        self.clock = clock
        self.unplugged = unplugged
        self.sleep = sleep
        self.loop = loop and recording.duration > 0
        self.blocking = True
        self.closed = False
        self._times = [t for t, _ in recording.reports]
        t0 = clock()
        self._cycle = 0
        self._index = 0
        period = self._period
        if self.loop and t0 >= period:
            self._cycle = int(t0 // period)
        self._index = self._first_at_or_after(t0 - self._cycle * period) if recording.reports else 0
        self._check()

    @property
    def _period(self) -> float:
        # a loop lasts the recording plus one mean report interval, so the last and first
        # reports are not delivered at the same instant
        n = len(self._times)
        return self.recording.duration + (self.recording.duration / (n - 1) if n > 1 else 1.0)

    def _first_at_or_after(self, t: float) -> int:
        import bisect
        return bisect.bisect_left(self._times, t - 1e-9)

    def _check(self) -> None:
        if self.closed:
            raise OSError("read error: device closed")
        if self.unplugged(self.clock()):
            raise OSError("read error: device unplugged (simulated)")

    def _next_due(self) -> float | None:
        """Clock time of the next report, or None at the end of a non-looping recording."""
        if self._index >= len(self._times):
            if not self.loop:
                return None
            self._index, self._cycle = 0, self._cycle + 1
        return self._times[self._index] + self._cycle * (self._period if self.loop else 0.0)

    # -- the hidapi device interface ----------------------------------------------------------
    def set_nonblocking(self, v: bool | int) -> int:
        self._check()
        self.blocking = not v
        return 0

    def get_report_descriptor(self, max_length: int = 4096) -> list[int]:
        self._check()
        return list(self.recording.descriptor[:max_length])

    def get_product_string(self) -> str:
        return self.recording.product

    def get_manufacturer_string(self) -> str:
        return ""

    def read(self, max_length: int = 64, timeout_ms: int = 0) -> list[int]:
        self._check()
        due = self._next_due()
        now = self.clock()
        if due is not None and due > now and (timeout_ms > 0 or self.blocking):
            wait = due - now
            if timeout_ms > 0:
                wait = min(wait, timeout_ms / 1000.0)
            self.sleep(max(0.0, wait))
            self._check()
            now = self.clock()
        if due is None or due > now + 1e-9:
            return []
        report = self.recording.reports[self._index][1]
        self._index += 1
        return list(report[:max_length])

    def close(self) -> None:
        self.closed = True


class ControllerReplaySource:
    """A device source with one device, the recording; ``unplug`` intervals ``[(t0, t1), ...]``
    in clock time make it vanish from ``enumerate()`` and make its player raise, so the whole
    hot-plug path (disconnect, neutral state, re-scan, reopen) runs on a replay."""

    def __init__(self, recording: Recording | str | Path, clock: Clock | None = None, *,
                 unplug: Iterable[tuple[float, float]] = (),
                 sleep: Callable[[float], None] = time.sleep,
                 loop: bool = False, path: str = "replay") -> None:
        self.recording = (recording if isinstance(recording, Recording)
                          else Recording.load(recording))
        self.clock = clock if clock is not None else RealTimeClock()
        self.intervals = [(float(a), float(b)) for a, b in unplug]
        self.sleep = sleep
        self.loop = loop
        app = parse_descriptor(self.recording.descriptor).controller_application
        self.info = DeviceInfo(path=path.encode(), vendor_id=self.recording.vendor_id,
                               product_id=self.recording.product_id, product=self.recording.product,
                               usage_page=app >> 16, usage=app & 0xFFFF)
        self.opened = 0

    name = "replay"

    def unplugged(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.intervals)

    def enumerate(self) -> list[DeviceInfo]:
        return [] if self.unplugged(self.clock()) else [self.info]

    def open(self, info: DeviceInfo) -> ReportPlayer:
        if info.path != self.info.path or self.unplugged(self.clock()):
            raise OSError(f"open failed: no device at {info.path_str}")
        self.opened += 1
        return ReportPlayer(self.recording, self.clock, unplugged=self.unplugged,
                            sleep=self.sleep, loop=self.loop)
