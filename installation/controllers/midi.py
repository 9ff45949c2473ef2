"""MIDI in: knobs, faders and pads of a MIDI controller as the installation's steering.

A lighting desk or a DJ controller speaks MIDI, not HID. Its messages (raw bytes, from a live
port or a recording: :class:`MidiControls` cannot tell which, so a replay exercises the path a
device takes) are decoded here:

- a control change (``cc:CHANNEL:NUMBER``, value 0-127) mapped to ``stick_x`` or ``stick_y``
  sets that axis (-1 at 0, +1 at 127, a dead zone around the middle), to ``trigger`` the jump
  rate's boost (0..1), as the game controller's stick and trigger do;
- a note-on (``note:CHANNEL:NUMBER``, velocity above 0) mapped to ``next``, ``record`` or
  ``attract`` is an action, once per press (note-off and velocity 0 are the release); attract
  toggles the attract rotation;
- MIDI clock (0xF8, start, continue, stop) goes to ``on_clock`` (the beats,
  :class:`installation.runtime.parts.beats.MidiClockBeats`).

MIDI learn: :meth:`MidiControls.learn` arms a target; the next control that moves (a control
change whose value changed, a note pressed) is mapped to it, and ``on_learned`` is told, so the
mapping can be stored in the config's ``[midi]`` table. Messages come from another thread (a
port's callback) and are queued; :meth:`MidiControls.poll` applies them on the caller's.
"""
from __future__ import annotations

import collections
import threading
from typing import Callable

from installation.controllers.mapping import Steering

AXES = ("stick_x", "stick_y")
ACTIONS = ("next", "record", "attract")
DEAD_ZONE = 0.08  # of the axis' half range: a knob left near its middle is at rest
CLOCK = frozenset((0xF8, 0xFA, 0xFB, 0xFC))
# without a [midi] map: the first two knobs and the first fader of many controllers on channel
# 1, and General MIDI's kick, side stick and snare pads on channel 10
DEFAULT_MAP = {"stick_x": "cc:1:21", "stick_y": "cc:1:22", "trigger": "cc:1:7",
               "next": "note:10:36", "record": "note:10:37", "attract": "note:10:38"}


def control_of(data: bytes) -> tuple[str, float] | None:
    """(control key, value 0..1) of a channel message; None for anything else. A note's value
    is 1 while pressed, 0 on release."""
    if len(data) < 3:
        return None
    kind, channel = data[0] & 0xF0, (data[0] & 0x0F) + 1
    if kind == 0xB0:
        return f"cc:{channel}:{data[1]}", data[2] / 127.0
    if kind in (0x90, 0x80):
        return f"note:{channel}:{data[1]}", 1.0 if kind == 0x90 and data[2] > 0 else 0.0
    return None


class MidiControls:
    """The state of a MIDI controller's mapped controls (see the module). ``mapping``: target ->
    control key, as in the config's ``[midi] map``."""

    def __init__(self, mapping: dict[str, str] | None = None,
                 on_clock: Callable[[int, float], None] | None = None,
                 on_learned: Callable[[str, str], None] | None = None):
        self.mapping = dict(mapping or {})
        self.on_clock, self.on_learned = on_clock, on_learned
        self.values: dict[str, float] = {}  # control key -> last value
        self.events: list[str] = []  # actions pressed since the last steer()
        self.learning: str | None = None
        self._queue: collections.deque[tuple[bytes, float]] = collections.deque(maxlen=4096)
        self._lock = threading.Lock()
        self.seen = 0

    def feed(self, data: bytes, t: float) -> None:
        """One message, from any thread. Clock messages go to ``on_clock`` at once (their
        timing is the beat's); the rest waits for :meth:`poll`."""
        data = bytes(data)
        if data and data[0] in CLOCK:
            if self.on_clock is not None:
                self.on_clock(data[0], t)
            return
        with self._lock:
            self._queue.append((data, t))

    def learn(self, target: str) -> None:
        """The next control that moves is mapped to ``target``."""
        if target not in AXES + ("trigger",) + ACTIONS:
            raise ValueError(f"unknown target {target!r}; use "
                             f"{', '.join(AXES + ('trigger',) + ACTIONS)}")
        self.learning = target

    def poll(self) -> None:
        with self._lock:
            pending, self._queue = list(self._queue), collections.deque(maxlen=4096)
        for data, _t in pending:
            self.seen += 1
            control = control_of(data)
            if control is not None:
                self._apply(*control)

    def _apply(self, key: str, value: float) -> None:
        before = self.values.get(key)
        self.values[key] = value
        if self.learning is not None and (value > 0 if key.startswith("note:")
                                          else before is not None and before != value):
            target, self.learning = self.learning, None
            self.mapping = {t: k for t, k in self.mapping.items() if k != key}
            self.mapping[target] = key
            if self.on_learned is not None:
                self.on_learned(target, key)
            return
        for action in ACTIONS:
            if self.mapping.get(action) == key and value > 0 and not before:
                self.events.append(action)

    def axis(self, target: str) -> float:
        key = self.mapping.get(target)
        if key is None or key not in self.values:
            return 0.0
        v = 2.0 * self.values[key] - 1.0
        return 0.0 if abs(v) < DEAD_ZONE else max(-1.0, min(1.0, v))

    def steer(self, steering: Steering) -> Steering:
        """``steering`` (the game controller's or OSC's) with the MIDI controller's: its stick
        where a knob is off its middle, the larger trigger, both sides' actions. Call once per
        frame, after :meth:`poll`."""
        x, y = self.axis("stick_x"), self.axis("stick_y")
        vector = (x, y) if (x or y) else steering.vector
        trigger_key = self.mapping.get("trigger")
        trigger = max(steering.jump_rate, self.values.get(trigger_key, 0.0) if trigger_key else 0.0)
        events, self.events = self.events, []
        names = {"next": "next_clip", "record": "record", "attract": "attract"}
        return Steering(steering.mode, vector, trigger,
                        steering.events + tuple(names[e] for e in events))
