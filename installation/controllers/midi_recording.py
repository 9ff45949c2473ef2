"""Recorded MIDI performances (JSON Lines), and their replay through the device's own path.

Format, one JSON object per line, as the HID recordings are::

    {"midi": 1, "port": "nanoKONTROL2 MIDI 1"}
    {"t": 0.012, "data": "b01540"}
    ...

``t`` is seconds from the start, ``data`` the message's bytes in hex exactly as the port gave
them. Each line is flushed as written, so a recording cut short is still readable.

A replay (``midi:replay:FILE``) feeds those bytes into the same
:class:`~installation.controllers.midi.MidiControls` a live port's callback feeds, on an
injectable clock: ``synth`` reads output frame t at recording time t / fps, the installation
on the monotonic clock from when it opened the replay.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from installation.errors import UserError
from installation.files import JsonLines, read_bounded

PREFIX = "midi:replay:"


class MidiRecordingError(UserError):
    """A file that is not a MIDI recording."""


@dataclass
class MidiRecording:
    port: str = ""
    messages: list[tuple[float, bytes]] = field(default_factory=list)

    def save(self, path: str | Path) -> None:
        with MidiRecordingWriter(path, self.port) as w:
            for t, data in self.messages:
                w.write(t, data)

    @classmethod
    def load(cls, path: str | Path) -> "MidiRecording":
        path = Path(path).expanduser()
        try:
            lines = read_bounded(path).splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise MidiRecordingError(f"{path}: cannot read a MIDI recording ({exc}); record one "
                                     "with `installation midi --record FILE`") from None
        try:
            head = json.loads(lines[0]) if lines else None
        except json.JSONDecodeError:
            head = None
        if not isinstance(head, dict) or head.get("midi") != 1:
            raise MidiRecordingError(f"{path}:1: not a MIDI recording (its first line must be "
                                     "{\"midi\": 1, \"port\": NAME})")
        rec, last = cls(str(head.get("port", ""))), 0.0
        for n, line in enumerate(lines[1:], start=2):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                t, data = float(row["t"]), bytes.fromhex(row["data"])
            except (ValueError, KeyError, TypeError):
                if n == len(lines):  # a torn last line: the recording was cut short
                    break
                raise MidiRecordingError(f"{path}:{n}: expected {{\"t\": SECONDS, \"data\": "
                                         "HEX}}") from None
            if t < last or not data:
                raise MidiRecordingError(f"{path}:{n}: times must not go back and a message "
                                         "has at least one byte")
            rec.messages.append((t, data))
            last = t
        return rec


class MidiRecordingWriter:
    """Writes a recording line by line, for ``installation midi --record``: whole when closed,
    nothing left by a failed write (a full disk), Ctrl-C keeps what was played
    (:class:`installation.files.JsonLines`)."""

    def __init__(self, path: str | Path, port: str):
        self._lines = JsonLines(Path(path).expanduser())
        self._lines.write({"midi": 1, "port": port})

    def write(self, t: float, data: bytes) -> None:
        self._lines.write({"t": round(t, 6), "data": bytes(data).hex()})

    def close(self) -> None:
        self._lines.close()

    def __enter__(self) -> "MidiRecordingWriter":
        return self

    def __exit__(self, *exc) -> None:
        self._lines.__exit__(*exc)


class MidiReplay:
    """Feeds a recording's messages to ``sink(data, t)`` as ``clock`` passes their times."""

    def __init__(self, recording: MidiRecording, clock: Callable[[], float]):
        self.recording, self.clock = recording, clock
        self._next = 0
        self.start = clock()

    def pump(self, sink: Callable[[bytes, float], None]) -> None:
        now = self.clock() - self.start
        messages = self.recording.messages
        while self._next < len(messages) and messages[self._next][0] <= now:
            t, data = messages[self._next]
            sink(data, self.start + t)
            self._next += 1

    @property
    def done(self) -> bool:
        return self._next >= len(self.recording.messages)


def replay_file(spec: str) -> Path | None:
    """The recording a ``midi:replay:FILE`` spec names; None for any other spec."""
    return Path(spec[len(PREFIX):]).expanduser() if spec.startswith(PREFIX) else None
