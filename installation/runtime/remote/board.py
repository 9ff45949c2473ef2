"""What the installation is doing, for the technician's browser and for Prometheus.

Every part of the runtime writes to one :class:`StatusBoard` (thread-safe, cheap enough to call
per frame); :class:`StatusServer` (:mod:`installation.runtime.remote.web_server`) serves it over
HTTP from its own event-loop thread, so no client can stall the picture:

* ``GET /status``: JSON (uptime, fps, dropped frames, current clip and regions, devices, parts,
  counters, the last 20 errors with their times);
* ``GET /metrics``: the Prometheus text exposition format (version 0.0.4);
* ``GET /`` and the routes of :mod:`installation.runtime.remote.web_routes`: the technician's page.

Beside what ``/status`` shows, the board carries what only the page needs (:meth:`page_info`:
the config as loaded, the last log lines, OSC counts), the preview picture the main loop hands
over while somebody watches it, and the queue actions cross to the main loop by
(:class:`installation.runtime.remote.web_actions.Controls`).

It listens on 127.0.0.1 by default. Off loopback a bearer token is required (the config refuses
to start without one, and so does the server); with a token configured every request but the
page's empty shell must carry ``Authorization: Bearer TOKEN``, or gets 401.
"""
from __future__ import annotations

import collections
import datetime as dt
import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from installation.runtime.remote.web_actions import Controls

log = logging.getLogger(__name__)

RECENT_ERRORS = 20
LOG_LINES = 40  # the last log lines the page shows
PREVIEW_WATCHED_SECONDS = 3.0  # the loop reads the picture back only this long after a request

# name -> help; each is exposed as installation_<name>_total and in /status "counters"
COUNTERS = {
    "frames_rendered": "Frames drawn to the output.",
    "dropped_frames": "Frames that never reached the viewer (late or skipped).",
    "clips_recorded": "Visitor clips recorded into the library.",
    "visitor_sessions": "Visitor sessions started (someone took the controller or was seen).",
}
# field -> (metric help or None for JSON only, expected type); set with StatusBoard.update
FIELDS: dict[str, tuple[str | None, tuple[type, ...]]] = {
    "fps": ("Frames per second shown, as last measured.", (int, float)),
    "open": ("1 while the gallery is open by its schedule, else 0.", (bool,)),
    "library_clips": ("Clips in the library, as of its last scan.", (int,)),
    "library_bytes": ("Bytes the library's clips take on disk, as of its last scan.", (int,)),
    "time_to_playable": ("Seconds from the start of the last visitor recording until it played.",
                         (int, float)),
    "state": (None, (str,)),  # e.g. "starting", "attract", "visitor", "recording", "closed"
    "clip": (None, (str,)),  # the clip on screen
    "regions": (None, (int, list, tuple)),  # the regions playing: ids or names, or how many
}


class BoardLogHandler(logging.Handler):
    """Copies every warning and error logged anywhere in the runtime into the board's recent
    errors (a stalled camera, a skipped clip, an unplugged controller), so the status page shows
    what the log says without anyone reading the log. The part is the record's ``part`` extra,
    else the last word of the logger's name."""

    def __init__(self, board: "StatusBoard"):
        super().__init__(logging.WARNING)
        self.board = board

    def emit(self, record: logging.LogRecord) -> None:
        try:
            part = getattr(record, "part", None) or record.name.rsplit(".", 1)[-1]
            self.board.record_error(part, record.getMessage())
        except Exception:  # noqa: BLE001 - logging must never raise into the caller
            self.handleError(record)


class BoardLogLines(logging.Handler):
    """Keeps the last :data:`LOG_LINES` log lines (info and up) for the page: what a technician
    would otherwise read with ``journalctl``."""

    def __init__(self, board: "StatusBoard"):
        super().__init__(logging.INFO)
        self.board = board
        self.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s",
                                            "%H:%M:%S"))

    def emit(self, record: logging.LogRecord) -> None:
        try:
            self.board.record_log_line(self.format(record))
        except Exception:  # noqa: BLE001 - logging must never raise into the caller
            self.handleError(record)


class RecentRate:
    """Frames per second over the last ``window`` seconds (the status's fps: what the screen
    does now, not the average since start, which hides a slowdown after a week)."""

    def __init__(self, window: float = 5.0):
        self.window = window
        self._marks: collections.deque[tuple[float, int]] = collections.deque()

    def update(self, now: float, count: int) -> float:
        marks = self._marks
        marks.append((now, count))
        while len(marks) > 2 and now - marks[1][0] >= self.window:
            marks.popleft()
        (t0, c0), (t1, c1) = marks[0], marks[-1]
        return (c1 - c0) / (t1 - t0) if t1 > t0 else 0.0


def _now_iso(wall: float) -> str:
    return dt.datetime.fromtimestamp(wall).astimezone().isoformat(timespec="seconds")


class StatusBoard:
    """The runtime's state, written by its parts and read by :class:`StatusServer`.

    ``set_device(name, state)``: a state of ``"ok"`` counts as up (metric 1), anything else
    (``"missing"``, ``"lost"``, ``"stalled"``, ``"off"``) as down. ``set_part(part, state)``:
    ``"running"`` counts as up. ``clock`` (monotonic) measures uptime; ``wall`` stamps errors.
    """

    def __init__(self, *, clock: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.time):
        self._clock, self._wall = clock, wall
        self._lock = threading.Lock()
        self._started, self._started_wall = clock(), wall()
        self._fields: dict[str, object] = dict.fromkeys(FIELDS)
        self._fields.update(state="starting", regions=[])
        self._counters = dict.fromkeys(COUNTERS, 0)
        self._devices: dict[str, dict] = {}
        self._parts: dict[str, dict] = {}
        self._errors: collections.deque[dict] = collections.deque(maxlen=RECENT_ERRORS)
        self._errors_total = 0
        self._log_lines: collections.deque[str] = collections.deque(maxlen=LOG_LINES)
        self._info: dict[str, object] = {}
        self._preview: tuple[int, np.ndarray | None] = (0, None)
        self._preview_asked = -1e9
        self.controls = Controls()  # actions for the main loop (the page's, OSC's)

    def update(self, **fields: object) -> None:
        """Set any of :data:`FIELDS` (None clears one), or a counter of :data:`COUNTERS` to an
        absolute count (what a part already counts itself, e.g. an output's ``dropped``).
        An unknown name is a TypeError, so a typo does not vanish silently."""
        for name, value in fields.items():
            kinds = (int,) if name in COUNTERS else FIELDS[name][1] if name in FIELDS else None
            if kinds is None:
                raise TypeError(f"unknown status field {name!r}; known: "
                                f"{', '.join([*FIELDS, *COUNTERS])}")
            allowed = kinds if name in COUNTERS else (type(None), *kinds)
            if not isinstance(value, allowed) or (isinstance(value, bool) and bool not in kinds):
                raise TypeError(f"status field {name!r} takes {kinds}, not {value!r}")
        with self._lock:
            for name, value in fields.items():
                target = self._counters if name in COUNTERS else self._fields
                target[name] = list(value) if isinstance(value, tuple) else value

    def count(self, name: str, n: int = 1) -> None:
        if name not in COUNTERS:
            raise KeyError(f"unknown counter {name!r}; known: {', '.join(COUNTERS)}")
        with self._lock:
            self._counters[name] += n

    def set_device(self, name: str, state: str, detail: str = "") -> None:
        with self._lock:
            self._devices[name] = self._entry(self._devices.get(name), state, detail=detail)

    def set_part(self, part: str, state: str) -> None:
        with self._lock:
            old = self._parts.get(part)
            self._parts[part] = self._entry(old, state, restarts=old["restarts"] if old else 0)

    def record_restart(self, part: str) -> None:
        with self._lock:
            entry = self._parts.setdefault(part, self._entry(None, "restarting", restarts=0))
            entry["restarts"] += 1

    def record_error(self, part: str, message: str) -> None:
        with self._lock:
            self._errors.append({"time": _now_iso(self._wall()), "part": part, "message": message})
            self._errors_total += 1

    def record_log_line(self, line: str) -> None:
        with self._lock:
            self._log_lines.append(line)

    def set_info(self, **info: object) -> None:
        """What the page shows beside ``/status`` (``config``, ``library``: the clip library,
        ``osc``: message counts, ``paused``, ``attract``, ``pinned``); replaced by key."""
        with self._lock:
            self._info.update(info)

    def page_info(self) -> dict:
        """The page's extras: a copy of :meth:`set_info`'s keys and the last log lines."""
        with self._lock:
            return {**self._info, "log": list(self._log_lines)}

    # --- the preview: the loop reads the output back only while somebody looks ---------------
    def ask_preview(self) -> None:
        """A client wants the picture (``/preview.jpg``)."""
        with self._lock:
            self._preview_asked = self._clock()

    def preview_wanted(self) -> bool:
        with self._lock:
            return self._clock() - self._preview_asked < PREVIEW_WATCHED_SECONDS

    def set_preview(self, image: np.ndarray) -> None:
        """The main loop's latest (downscaled, BGR) output frame; the server encodes it."""
        with self._lock:
            self._preview = (self._preview[0] + 1, image)

    def preview(self) -> tuple[int, np.ndarray | None]:
        """(a number that changes with every new picture, the picture or None)."""
        with self._lock:
            return self._preview

    def _entry(self, old: dict | None, state: str, **extra: object) -> dict:
        since = old["since"] if old and old["state"] == state else _now_iso(self._wall())
        return {"state": state, "since": since, **extra}

    def snapshot(self) -> dict:
        """Everything, JSON-ready; what ``GET /status`` returns."""
        with self._lock:
            return {
                "uptime_seconds": round(self._clock() - self._started, 3),
                "started": _now_iso(self._started_wall),
                "now": _now_iso(self._wall()),
                **{k: (list(v) if isinstance(v, list) else v) for k, v in self._fields.items()},
                "dropped_frames": self._counters["dropped_frames"],
                "devices": {k: dict(v) for k, v in self._devices.items()},
                "parts": {k: dict(v) for k, v in self._parts.items()},
                "counters": dict(self._counters),
                "errors_total": self._errors_total,
                "recent_errors": list(self._errors),
            }

    def metrics(self) -> str:
        """The Prometheus text exposition format; what ``GET /metrics`` returns."""
        s = self.snapshot()
        out: list[str] = []

        def family(name: str, kind: str, help_text: str,
                   samples: list[tuple[dict, object]]) -> None:
            out.extend([f"# HELP {name} {help_text}", f"# TYPE {name} {kind}"])
            out.extend(f"{name}{_labels(labels)} {_number(value)}" for labels, value in samples
                       if value is not None)

        family("installation_uptime_seconds", "gauge", "Seconds since the runtime started.",
               [({}, s["uptime_seconds"])])
        for name, (help_text, _) in FIELDS.items():
            if help_text:
                family(f"installation_{name}", "gauge", help_text, [({}, s[name])])
        for name, help_text in COUNTERS.items():
            family(f"installation_{name}_total", "counter", help_text, [({}, s["counters"][name])])
        family("installation_errors_total", "counter", "Errors reported by any part.",
               [({}, s["errors_total"])])
        family("installation_part_restarts_total", "counter", "Restarts of each runtime part.",
               [({"part": p}, e["restarts"]) for p, e in s["parts"].items()])
        family("installation_part_up", "gauge", "1 while the part is running, else 0.",
               [({"part": p}, e["state"] == "running") for p, e in s["parts"].items()])
        family("installation_device_up", "gauge", "1 while the device works, else 0.",
               [({"device": d}, e["state"] == "ok") for d, e in s["devices"].items()])
        return "\n".join(out) + "\n"


def _labels(labels: dict[str, str]) -> str:
    if not labels:
        return ""
    esc = {k: str(v).replace("\\", r"\\").replace("\n", r"\n").replace('"', r'\"')
           for k, v in labels.items()}
    return "{" + ",".join(f'{k}="{v}"' for k, v in esc.items()) + "}"


def _number(value: object) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        if value != value:
            return "NaN"
        if value in (float("inf"), float("-inf")):
            return "+Inf" if value > 0 else "-Inf"
    return repr(value)
