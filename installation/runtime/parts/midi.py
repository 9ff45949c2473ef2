"""``[midi] port``: a MIDI controller steering the gallery, with hot-plug and MIDI learn.

The port is watched by a supervised part (``midi``): every :data:`SCAN_SECONDS` it lists the
inputs (mido over python-rtmidi) and opens the configured one when it appears (``auto``: the
first; a name: the first that contains it), closes it when it goes, and says each in the log:
a controller unplugged mid-show is a line, and the show goes on; so is a machine with no MIDI
system at all (no ALSA sequencer), said once. ``replay:FILE`` plays a recorded performance on
the monotonic clock from the run's start, through the same
:class:`~installation.controllers.midi.MidiControls` a port's callback feeds.

MIDI learn (the technician's page): :meth:`MidiPart.learn` arms a target; the next control
moved is mapped to it and the mapping is written into the config file's ``[midi]`` table
(:func:`store_map`), so it holds after a restart.
"""
from __future__ import annotations

import logging
import re
import time
from pathlib import Path

from capture.durable import atomic_file
from installation.controllers.midi import DEFAULT_MAP, MidiControls
from installation.controllers.midi_recording import MidiRecording, MidiReplay
from installation.runtime.parts.supervisor import Part

log = logging.getLogger(__name__)
SCAN_SECONDS = 1.0


class MidiPart(Part):
    """The port watcher (see the module); ``controls`` is what the main loop steers with."""

    name = "midi"
    idle_sleep = 0.05

    def __init__(self, section, clock_beats=None, config_path: str | None = None,
                 clock=time.monotonic, board=None):
        super().__init__()
        self.board = board  # the status page's device list says how the port is
        self.port_spec, self.config_path, self._clock = section.port, config_path, clock
        self.controls = MidiControls(
            section.map or DEFAULT_MAP,
            on_clock=clock_beats.feed if clock_beats is not None else None,
            on_learned=self._learned)
        self.port = None  # the open mido port
        self.port_name: str | None = None
        self._next_scan = 0.0
        self._said_none = False
        self.replay = None
        if section.port.startswith("replay:"):
            self.replay = MidiReplay(MidiRecording.load(section.port[len("replay:"):]), clock)

    def poll(self) -> None:
        """On the main loop, once per frame: a replay's messages up to now (on the gallery's
        clock, so a replay is the same whatever the machine's speed), then what came."""
        if self.replay is not None:
            self.replay.pump(self.controls.feed)
        self.controls.poll()

    def step(self) -> bool:
        if self.replay is not None:
            return False  # poll() plays it
        now = self._clock()
        if now >= self._next_scan:
            self._next_scan = now + SCAN_SECONDS
            self._scan()
        return False

    def _scan(self) -> None:
        try:
            import mido
            names = mido.get_input_names()
        except Exception as exc:  # noqa: BLE001 - no rtmidi, no ALSA sequencer: the same
            if not self._said_none:
                self._said_none = True
                self._device("missing", "no MIDI system on this machine")
                log.warning("MIDI: no MIDI system here (%s); the show goes on without MIDI",
                            str(exc).splitlines()[0][:160], extra={"part": self.name})
            return
        if self.port_name is not None and self.port_name not in names:
            log.warning("MIDI port %r disconnected; the show goes on", self.port_name,
                        extra={"part": self.name})
            self._device("missing", f"{self.port_name} disconnected")
            self._close()
        if self.port is None:
            wanted = [n for n in names if self.port_spec == "auto" or self.port_spec in n]
            if wanted:
                self.port = mido.open_input(wanted[0], callback=self._message)
                self.port_name = wanted[0]
                log.info("MIDI port %r connected", wanted[0], extra={"part": self.name})
                self._device("ok", wanted[0])
            elif not self._said_none:
                self._device("missing", f"no port matches {self.port_spec!r}")

    def _device(self, state: str, detail: str) -> None:
        if self.board is not None:
            self.board.set_device("midi", state, detail)

    def _message(self, message) -> None:
        self.controls.feed(bytes(message.bytes()), self._clock())

    def _close(self) -> None:
        if self.port is not None:
            try:
                self.port.close()
            except Exception:  # noqa: BLE001 - a port that is gone may fail to close
                pass
        self.port, self.port_name = None, None

    def teardown(self) -> None:
        self._close()

    def learn(self, target: str) -> None:
        self.controls.learn(target)
        log.info("MIDI learn: move the control for %s", target, extra={"part": self.name})

    def _learned(self, target: str, key: str) -> None:
        log.info("MIDI learn: %s = %s", target, key, extra={"part": self.name})
        if self.config_path is not None:
            try:
                store_map(self.config_path, self.controls.mapping)
            except OSError as exc:
                log.warning("MIDI learn: cannot store the mapping in %s (%s); it holds until "
                            "the installation stops", self.config_path, exc,
                            extra={"part": self.name})


_HEADER = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\-\" ]+?)\s*\]\s*(#.*)?$")


def store_map(path: str | Path, mapping: dict[str, str]) -> None:
    """Write ``mapping`` as the ``[midi.map]`` table of the TOML config at ``path``: the
    table's lines replaced where it has one (an inline ``map = {...}`` under ``[midi]`` too),
    else added after ``[midi]`` or at the end; every other line as it was."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    table = ["[midi.map]", *(f'{t} = "{k}"' for t, k in sorted(mapping.items()))]
    out, section, placed = [], None, False
    for line in lines:
        header = _HEADER.match(line)
        if header and not line.lstrip().startswith("[["):
            name = header[1].replace(" ", "").replace('"', "")
            if section == "midi" and name != "midi.map" and not placed:
                out, placed = [*out, *table, ""], True  # [midi] ends: its table goes here
            section = name
            if name == "midi.map":
                out, placed = [*out, *table], True
                continue
        if section == "midi.map" or (section == "midi" and re.match(r"\s*map\s*=", line)):
            continue  # the old table's lines, or an inline table: [midi.map] replaces them
        out.append(line)
    if not placed:
        out += ([] if section == "midi" else ["", "[midi]"]) + table
    with atomic_file(path) as f:
        f.write("\n".join(out) + "\n")


def open_midi(cfg, beats, clock=time.monotonic, board=None) -> MidiPart | None:
    """The ``[midi]`` part of a run (None for port "none") on the gallery's ``clock``; its
    MIDI clock marks ``beats``."""
    if cfg.midi.port == "none":
        return None
    from installation.runtime.parts.beats import MidiClockBeats
    return MidiPart(cfg.midi, MidiClockBeats(beats), cfg.source_path, clock, board)
