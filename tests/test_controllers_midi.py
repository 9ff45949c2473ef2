"""MIDI in: a recorded performance replayed through the same MidiControls a port's callback
feeds (knob right then left, a fader, a pad, MIDI clock), MIDI learn into the config file's
[midi] table, hot-plug on a port list that changes, and a machine without any MIDI system."""
from __future__ import annotations

import logging
import sys
from contextlib import nullcontext
from types import SimpleNamespace

import numpy as np
import pytest

from installation.controllers.mapping import Steering
from installation.controllers.midi import DEFAULT_MAP, MidiControls, control_of
from installation.controllers.midi_recording import MidiRecording, MidiRecordingError, MidiReplay
from installation.runtime.config import load_config, parse_config
from installation.runtime.parts.beats import BeatInbox, MidiClockBeats
from installation.runtime.parts.midi import MidiPart, store_map
from installation.runtime.remote.board import StatusBoard

MAP = {"stick_x": "cc:1:21", "stick_y": "cc:1:22", "trigger": "cc:1:7", "next": "note:10:36",
       "attract": "note:10:37"}


def performance() -> MidiRecording:
    """0.5-2 s the x knob turns right and stays; 2-3.5 s it goes left; the fader rises at 3 s;
    the next pad is hit at 4 s (on, off); 120 bpm MIDI clock from a start at 0."""
    rec = MidiRecording("test controller")
    rows = [(0.0, bytes([0xFA]))]
    rows += [(k * 0.5 / 24, bytes([0xF8])) for k in range(24 * 9)]
    rows += [(0.5 + 0.1 * k, bytes([0xB0, 21, 64 + 6 * k])) for k in range(11)]  # to 124
    rows += [(2.0 + 0.1 * k, bytes([0xB0, 21, 124 - 12 * k])) for k in range(11)]  # to 4
    rows += [(3.0, bytes([0xB0, 7, 127])), (4.0, bytes([0x99, 36, 100])),
             (4.1, bytes([0x89, 36, 0]))]
    rec.messages = sorted(rows, key=lambda r: r[0])
    return rec


def test_control_keys():
    assert control_of(bytes([0xB3, 21, 127])) == ("cc:4:21", 1.0)
    assert control_of(bytes([0x99, 36, 100])) == ("note:10:36", 1.0)
    assert control_of(bytes([0x99, 36, 0])) == ("note:10:36", 0.0)  # velocity 0 is note-off
    assert control_of(bytes([0x89, 36, 64])) == ("note:10:36", 0.0)
    assert control_of(bytes([0xF8])) is None and control_of(bytes([0xE0, 0, 64])) is None


def test_a_replayed_performance_steers_as_the_device_would(tmp_path):
    path = tmp_path / "perf.jsonl"
    performance().save(path)
    now = [0.0]
    inbox = BeatInbox()
    cfg = parse_config(f'[midi]\nport = "replay:{path}"\nmap = {{stick_x = "cc:1:21", '
                       'stick_y = "cc:1:22", trigger = "cc:1:7", next = "note:10:36"}\n', "t")
    part = MidiPart(cfg.midi, MidiClockBeats(inbox), clock=lambda: now[0])
    seen = {}
    for frame in range(int(5.0 * 30)):
        now[0] = frame / 30.0
        part.poll()  # the main loop's, once a frame
        seen[frame] = part.controls.steer(Steering("direction", None, 0.2, ("record",)))
    assert seen[10].vector is None and seen[10].jump_rate == 0.2  # knob in the middle
    assert seen[60].vector[0] > 0.9 and seen[60].vector[1] == 0.0  # turned right, held
    assert seen[105].vector[0] < -0.9  # left
    assert seen[95].jump_rate == pytest.approx(1.0)  # the fader wins over the trigger's 0.2
    nexts = [f for f, s in seen.items() if "next_clip" in s.events]
    assert nexts == [120]  # the pad's press at 4 s, once; its release is no second press
    assert all("record" in s.events for s in seen.values())  # the controller's still count
    inbox.tick(0, 0.0, 30.0)
    assert inbox.counts["midi"] == 9  # a beat every 24 clock pulses, 4.5 s at 120 bpm


def test_a_recording_cut_short_is_read_to_its_last_whole_line(tmp_path):
    path = tmp_path / "cut.jsonl"
    performance().save(path)
    text = path.read_text()
    path.write_text(text[:-7])
    assert len(MidiRecording.load(path).messages) == len(performance().messages) - 1
    (tmp_path / "bad.jsonl").write_text('{"descriptor": "05"}\n')
    with pytest.raises(MidiRecordingError, match="not a MIDI recording"):
        MidiRecording.load(tmp_path / "bad.jsonl")


def test_midi_learn_maps_the_next_control_moved_and_stores_it(tmp_path):
    config = tmp_path / "gallery.toml"
    config.write_text('# the gallery\n[midi]\nport = "auto"  # any controller\n'
                      'map = {next = "note:10:36"}\n\n[osc]\nlisten = "127.0.0.1:9000"\n')
    part = MidiPart(load_config(config).midi, config_path=str(load_config(config).source_path))
    part.learn("stick_x")
    part.controls.feed(bytes([0xB0, 30, 64]), 0.0)  # first value of a knob: no move yet
    part.controls.feed(bytes([0xB0, 30, 70]), 0.1)  # it moved
    part.controls.feed(bytes([0xB0, 30, 127]), 0.2)
    part.controls.poll()
    assert part.controls.mapping == {"next": "note:10:36", "stick_x": "cc:1:30"}
    assert part.controls.axis("stick_x") == 1.0  # steering with it at once
    part.learn("record")
    part.controls.feed(bytes([0x90, 36, 90]), 0.3)  # the next pad now records instead
    part.controls.poll()
    again = load_config(config)
    assert again.midi.map == {"record": "note:1:36", "stick_x": "cc:1:30",
                              "next": "note:10:36"}
    assert again.osc.listen == "127.0.0.1:9000" and again.midi.port == "auto"
    assert "# the gallery" in config.read_text()
    with pytest.raises(ValueError, match="unknown target"):
        part.learn("volume")


@pytest.mark.parametrize("text", ["", '[osc]\nlisten = "127.0.0.1:9"\n',
                                  '[midi]\nport = "auto"\n[midi.map]\nnext = "note:1:1"\n'
                                  'record = "note:1:2"\n[osc]\nlisten = "127.0.0.1:9"\n'])
def test_store_map_writes_one_midi_map_table(tmp_path, text):
    path = tmp_path / "g.toml"
    path.write_text(text)
    store_map(path, {"trigger": "cc:2:7"})
    cfg = load_config(path)
    assert cfg.midi.map == {"trigger": "cc:2:7"}
    assert path.read_text().count("[midi.map]") == 1


class FakeMido:
    """mido's port functions over a list of names the test changes (a controller plugged in
    and out)."""

    def __init__(self):
        self.names: list[str] = []
        self.opened: list[str] = []

    def get_input_names(self):
        return list(self.names)

    def open_input(self, name, callback):
        self.opened.append(name)
        return SimpleNamespace(close=lambda: None, name=name, callback=callback)


def test_hot_plug_is_logged_and_the_part_goes_on(monkeypatch, caplog):
    fake = FakeMido()
    monkeypatch.setitem(sys.modules, "mido", fake)
    now = [0.0]
    board = StatusBoard()
    part = MidiPart(SimpleNamespace(port="KONTROL", map=MAP), clock=lambda: now[0], board=board)
    states = []
    with caplog.at_level(logging.INFO):
        for names in ([], ["Midi Through"], ["Midi Through", "nanoKONTROL2 1"], ["Midi Through"],
                      ["nanoKONTROL2 1"]):
            fake.names = names
            now[0] += 1.5
            part.step()
            states.append(board.snapshot()["devices"]["midi"]["state"])
    assert states == ["missing", "missing", "ok", "missing", "ok"]  # the page's device list
    assert fake.opened == ["nanoKONTROL2 1", "nanoKONTROL2 1"]
    said = [r.getMessage() for r in caplog.records if r.name == "installation.runtime.parts.midi"]
    assert said == ["MIDI port 'nanoKONTROL2 1' connected",
                    "MIDI port 'nanoKONTROL2 1' disconnected; the show goes on",
                    "MIDI port 'nanoKONTROL2 1' connected"]
    part.port.callback(SimpleNamespace(bytes=lambda: [0xB0, 21, 127]))  # a live message
    part.controls.poll()
    assert part.controls.axis("stick_x") == 1.0


def test_no_midi_system_is_said_once(monkeypatch, caplog):
    class NoAlsa(FakeMido):
        def get_input_names(self):
            raise SystemError("MidiInAlsa::initialize: error creating ALSA sequencer client")

    monkeypatch.setitem(sys.modules, "mido", NoAlsa())
    now = [0.0]
    part = MidiPart(SimpleNamespace(port="auto", map={}), clock=lambda: now[0])
    with caplog.at_level(logging.WARNING):
        for _ in range(3):
            now[0] += 2
            assert part.step() is False
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and "no MIDI system here" in lines[0] and "goes on" in lines[0]


def test_a_replay_feeds_on_its_clock():
    rec = MidiRecording("x", [(0.0, bytes([0xB0, 1, 1])), (1.0, bytes([0xB0, 1, 2]))])
    now = [10.0]
    replay = MidiReplay(rec, lambda: now[0])
    got = []
    replay.pump(lambda data, t: got.append((data, t)))
    now[0] = 10.99
    replay.pump(lambda data, t: got.append((data, t)))
    assert got == [(bytes([0xB0, 1, 1]), 10.0)] and not replay.done
    now[0] = 11.0
    replay.pump(lambda data, t: got.append((data, t)))
    assert replay.done and got[-1] == (bytes([0xB0, 1, 2]), 11.0)
    controls = MidiControls(MAP)
    assert controls.steer(Steering()) == Steering()


def test_synth_takes_a_midi_performance(tmp_path, fixture_clips):
    """``synth --controller midi:replay:FILE``: the knob turned right, then left, steers the
    block's motion as the game controller's stick does (direction control)."""
    import json

    from helpers import run_cli

    perf = tmp_path / "perf.jsonl"
    performance().save(perf)
    seq = tmp_path / "seq.json"
    result = run_cli("synth", str(fixture_clips["back_and_forth"]), "--frames", "100",
                     "--controller", f"midi:replay:{perf}", "--sequence-out", str(seq))
    assert result.returncode == 0, result.stderr
    frames = json.loads(seq.read_text())["frames"]
    truth = json.loads(fixture_clips["back_and_forth"].with_suffix(".json").read_text())
    direction = truth["direction"]
    right = [direction[f] for f in frames[45:60]]  # the knob held right from 1.1 s
    assert sum(d > 0 for d in right) >= 0.8 * len(right)
    bad = run_cli("synth", str(fixture_clips["back_and_forth"]), "--frames", "10",
                  "--controller", f"midi:replay:{tmp_path / 'none.jsonl'}")
    assert bad.returncode == 2 and "cannot read a MIDI recording" in bad.stderr


def test_midi_learn_from_the_technicians_page(tmp_path):
    """POST /control/midi-learn/TARGET on the status server, carried out by the loop's
    actions: the next knob moved steers, and the config file holds it."""
    import threading

    from installation.runtime.remote.board import StatusBoard
    from installation.runtime.remote.web_actions import GalleryActions
    from installation.runtime.remote.web_server import StatusServer
    from web_helpers import call_json

    config = tmp_path / "gallery.toml"
    config.write_text('[midi]\nport = "auto"\n')
    part = MidiPart(load_config(config).midi, config_path=str(config))
    board = StatusBoard()
    gallery = SimpleNamespace(board=board, paused=False, attract=True,
                              parts=SimpleNamespace(midi=part))
    actions = GalleryActions(gallery, board.controls, str(tmp_path))
    done = threading.Event()

    def loop():  # the gallery's loop, draining the page's actions
        while not done.is_set():
            actions.run_pending(0.0)
            done.wait(0.01)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        with StatusServer(board, "127.0.0.1:0") as server:
            code, answer = call_json(server.url + "/control/midi-learn/trigger", "POST", {})
            assert code == 200 and answer["learning"] == "trigger"
            code, answer = call_json(server.url + "/control/midi-learn/volume", "POST", {})
            assert code == 400 and "unknown target" in answer["error"]
            gallery.parts.midi = None
            code, answer = call_json(server.url + "/control/midi-learn/next", "POST", {})
            assert code == 409 and '[midi] port is "none"' in answer["error"]
    finally:
        done.set()
        thread.join()
    for value in (10, 40):
        part.controls.feed(bytes([0xB2, 7, value]), 0.0)
    part.controls.poll()
    assert part.controls.mapping["trigger"] == "cc:3:7"
    assert load_config(config).midi.map == {**DEFAULT_MAP, "trigger": "cc:3:7"}


class PlayingPort(FakeMido):
    """A port that plays messages into its callback as soon as it is opened, on the command's
    clock (a list of times the test advances)."""

    def __init__(self, now: list[float], messages):
        super().__init__()
        self.now, self.messages = now, messages

    def open_input(self, name, callback):
        for t, data in self.messages:
            self.now[0] = t
            callback(SimpleNamespace(bytes=lambda data=data: list(data)))
        self.now[0] = 100.0  # the recording's time is up
        return nullcontext()


def test_installation_midi_records_what_replays(tmp_path, monkeypatch, capsys):
    from installation import cli
    from installation.commands import midi as midi_command

    now = [0.0]
    perf = performance()
    fake = PlayingPort(now, perf.messages)
    fake.names = ["nanoKONTROL2 1"]
    monkeypatch.setitem(sys.modules, "mido", fake)
    monkeypatch.setattr(midi_command, "clock", lambda: now[0])
    assert cli.main(["midi"]) == 0 and "nanoKONTROL2 1" in capsys.readouterr().out
    out = tmp_path / "perf.jsonl"
    assert cli.main(["midi", "--record", str(out), "--seconds", "30"]) == 0
    got = MidiRecording.load(out).messages  # times to the microsecond
    assert [d for _, d in got] == [d for _, d in perf.messages]
    assert np.allclose([t for t, _ in got], [t for t, _ in perf.messages], atol=1e-6)
    assert MidiRecording.load(out).port == "nanoKONTROL2 1"
    assert cli.main(["midi", "--record", str(out), "--port", "Launchpad"]) == 2
    assert "no MIDI input port named 'Launchpad'" in capsys.readouterr().err
