"""OSC in and out on real UDP sockets: the stick taking over while messages arrive, ranges and
the trigger, actions queued for the loop, refusals, a bounded flood, the jumps sent out, and
the [osc] config."""
from __future__ import annotations

import re
import socket
import threading
from types import SimpleNamespace

import pytest
from pythonosc.osc_message_builder import OscMessageBuilder
from pythonosc.udp_client import SimpleUDPClient

from fake_clock import FakeClock
from helpers import ROOT, run_cli
from installation.controllers import Steering
from installation.runtime.config import ConfigError, parse_config
from installation.runtime.remote import osc
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.osc import OscInput, OscLink, OscOutput
from installation.runtime.remote.web_actions import QUEUE_SIZE
from web_helpers import OscReceiver, wait_for


def message(address: str, *args) -> bytes:
    builder = OscMessageBuilder(address)
    for arg in args:
        builder.add_arg(arg)
    return builder.build().dgram


@pytest.fixture
def reader():
    board, clock = StatusBoard(), FakeClock(1000.0)
    board.controls.attached = True  # as while a gallery runs; the test drains the queue itself
    osc_in = OscInput("127.0.0.1:0", [], board, zones=4, clock=clock)
    yield osc_in, board, clock
    osc_in.close()


def test_the_stick_takes_over_while_messages_arrive(reader):
    osc_in, board, clock = reader
    pad = Steering("direction", (0.0, 1.0), 0.0, ("record",))
    assert osc_in.steer(pad) is pad  # nothing arrived: the controller steers
    client = SimpleUDPClient(*osc_in.address)
    client.send_message("/vt/stick", [0.5, -0.25])
    client.send_message("/vt/trigger", 0.75)
    wait_for(lambda: osc_in.counts["received"] == 2, 30, what="two messages read")
    steering = osc_in.steer(pad)
    assert steering == Steering("direction", (0.5, -0.25), 0.75, ("record",))
    clock.now += osc.TAKEOVER_SECONDS + 0.01  # the messages stopped: the controller again
    assert osc_in.steer(pad) is pad


def test_range_picks_the_middle_of_zone_k(reader):
    osc_in, _, _ = reader
    for k, x in ((0, -0.75), (1, -0.25), (3, 0.75)):
        osc_in._packet(message("/vt/range", k), "127.0.0.1")
        assert osc_in.steer(Steering()) == Steering("range", (x, 0.0), 0.0)
    osc_in._packet(message("/vt/range", 4), "127.0.0.1")  # 4 zones: 0..3
    osc_in._packet(message("/vt/range", 1.0), "127.0.0.1")
    assert osc_in.counts["malformed"] == 2 and osc_in.steer(Steering()).vector == (0.75, 0.0)


def test_actions_are_queued_for_the_loop(reader):
    osc_in, board, _ = reader
    for data in (message("/vt/next"), message("/vt/record"), message("/vt/attract", 0),
                 message("/vt/attract", 1)):
        osc_in._packet(data, "127.0.0.1")
    queued = [(action, args) for action, args, _ in board.controls.drain()]
    assert queued == [("next", {}), ("record", {}), ("attract", {"on": False}),
                      ("attract", {"on": True})]
    osc_in._packet(message("/vt/attract", 2), "127.0.0.1")
    osc_in._packet(message("/vt/next", 1), "127.0.0.1")
    assert board.controls.drain() == [] and osc_in.counts["malformed"] == 2


def test_other_senders_are_refused_unless_allowed():
    board = StatusBoard()
    osc_in = OscInput("127.0.0.1:0", ["192.0.2.7"], board, zones=4)
    try:
        osc_in._packet(message("/vt/stick", 1.0, 0.0), "192.0.2.8")
        assert osc_in.counts["refused"] == 1 and osc_in.steer(Steering()) == Steering()
        osc_in._packet(message("/vt/stick", 1.0, 0.0), "192.0.2.7")
        osc_in._packet(message("/vt/stick", 0.0, 1.0), "::ffff:127.0.0.1")
        assert osc_in.counts["refused"] == 1 and osc_in.steer(Steering()).vector == (0.0, 1.0)
    finally:
        osc_in.close()


def test_a_flood_is_bounded_and_counted(reader):
    osc_in, board, clock = reader
    for _ in range(osc.BURST + 50):  # all at one instant: only the burst gets through
        osc_in._packet(message("/vt/next"), "127.0.0.1")
    assert osc_in.counts["received"] == osc.BURST and osc_in.counts["dropped"] == 50
    assert len(board.controls.drain()) == QUEUE_SIZE  # the action queue refused the rest
    clock.now += 10.5 / osc.MAX_RATE  # time refills the bucket at MAX_RATE a second
    for _ in range(20):
        osc_in._packet(message("/vt/trigger", 0.5), "127.0.0.1")
    assert osc_in.counts["received"] == osc.BURST + 10


def test_counts_reach_the_page(reader):
    osc_in, board, _ = reader
    SimpleUDPClient(*osc_in.address).send_message("/vt/what", 1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        raw.sendto(b"\x00garbage", osc_in.address)
    info = wait_for(lambda: (board.page_info().get("osc") or {}).get("malformed") and
                    board.page_info()["osc"], 30, what="the counts on the board")
    assert info == {"received": 1, "malformed": 1, "unknown": 1, "refused": 0, "dropped": 0}


def test_jumps_clip_and_flags_go_out():
    receiver = OscReceiver()
    link = OscLink(SimpleNamespace(listen=None, allow=[], send=[receiver.target]),
                   StatusBoard(), zones=4)
    try:
        link.clip("a")
        for jumps in ([], [(1, 6, 40)], [(0, 12, 3)], [], [(1, 0, 9)]):
            link.frame(SimpleNamespace(jumps=jumps))  # what the show's players said
        link.flags(recording=True, visitor=True)
        link.flags(recording=True, visitor=True)
        link.flags(recording=False, visitor=True)
        wait_for(lambda: len(receiver.messages) >= 6, 30, what="six messages")
        assert receiver.of("/vt/clip") == [["a"]]
        assert receiver.of("/vt/jump") == [[1, 6, 40], [0, 12, 3], [1, 0, 9]]
        assert receiver.of("/vt/recording") == [[1], [0]] and receiver.of("/vt/visitor") == [[1]]
    finally:
        link.close()
        receiver.close()


def test_a_full_send_queue_drops_instead_of_waiting(monkeypatch):
    monkeypatch.setattr(osc, "SEND_QUEUE", 4)
    out = OscOutput(["127.0.0.1:9"])
    release, sent = threading.Event(), []

    class StuckSocket:  # a send that hangs (a network in trouble) until released
        def sendto(self, data, address):
            release.wait(30)
            sent.append(data)

        def close(self):
            pass

    out._sockets = {family: StuckSocket() for family in out._sockets}
    try:
        for _ in range(50):
            out.send("/vt/jump", 0, 1, 5)  # returns at once: the loop never waits
        assert out.dropped >= 50 - 4 - 1  # the queue's 4, and one the sender holds
    finally:
        release.set()
        out.close()
    assert len(sent) == 50 - out.dropped


def only_problem(text: str) -> str:
    with pytest.raises(ConfigError) as info:
        parse_config(text, "g.toml")
    assert len(info.value.problems) == 1
    return info.value.problems[0]


def test_the_osc_config():
    assert parse_config("", "g").osc.listen is None  # off by default
    cfg = parse_config("[osc]\nlisten = '0.0.0.0:9000'\nallow = ['192.168.1.20']\n"
                       "send = ['127.0.0.1:9001', '[::1]:9002']", "g").osc
    assert cfg.allow == ["192.168.1.20"] and len(cfg.send) == 2
    assert only_problem("[osc]\nlisten = '0.0.0.0:9000'").startswith(
        "g.toml: osc.allow: is required because listen = \"0.0.0.0:9000\" is reachable")
    assert only_problem("[osc]\nlisten = 'here'").startswith("g.toml: osc.listen: \"here\" is "
                                                             "not HOST:PORT")
    assert "is not an IP address" in only_problem("[osc]\nallow = ['gallery-pc']")
    assert "port 0 is nowhere to send to" in only_problem("[osc]\nsend = ['127.0.0.1:0']")
    assert only_problem("[osc]\nsned = []").startswith("g.toml: osc.sned: unknown key")


def test_the_example_configs_osc_lines_load_uncommented():
    text = (ROOT / "gallery.toml").read_text()
    section = text[text.index("[osc]"):]
    section = section[:section.index("\n[", 1)]
    uncommented = re.sub(r"(?m)^# (listen|allow|send) =", r"\1 =", section)
    cfg = parse_config(uncommented, "gallery.toml").osc
    assert cfg.listen == "127.0.0.1:9000" and cfg.send == ["127.0.0.1:9001"]
    assert cfg.allow == ["192.168.1.20"]


def test_a_port_in_use_and_an_unknown_host_name_the_key():
    board = StatusBoard()
    first = OscInput("127.0.0.1:0", [], board, zones=1)
    try:
        with pytest.raises(ValueError, match=r'^osc.listen = "127.0.0.1:\d+": cannot listen'):
            OscInput("127.0.0.1:%d" % first.address[1], [], board, zones=1)
    finally:
        first.close()
    with pytest.raises(ValueError, match=r'^osc.send: "no-such-host.invalid:9001": cannot find'):
        OscOutput(["no-such-host.invalid:9001"])


def test_run_with_the_osc_port_taken_is_one_line(tmp_path, fixture_clips):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        config = tmp_path / "gallery.toml"
        config.write_text(
            f'[camera]\nsource = "replay:{fixture_clips["pendulum"]}"\n'
            f'[library]\nstore = "{tmp_path / "library"}"\n'
            f'[display]\noutput = "headless"\nsize = [160, 120]\n'
            f'[controller]\ndevice = "none"\n[status]\nlisten = "127.0.0.1:0"\n'
            f'[logging]\npath = "{tmp_path / "log.jsonl"}"\n'
            f'[osc]\nlisten = "127.0.0.1:{port}"\n')
        done = run_cli("run", "--config", str(config), "--seconds", "5")
    assert done.returncode == 2, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith(f'installation run: error: osc.listen = "127.0.0.1:{port}": cannot '
                           "listen there") and "Traceback" not in done.stderr


def test_a_show_reports_the_jumps_its_players_take_and_no_other(fixture_clips):
    """/vt/jump comes from the players: every reported jump is a step the player took that is
    not plain playback, and a new show of the same clip starting elsewhere is no jump."""
    from capture import load_clip
    from installation.runtime.show import build_show
    from installation.texture.analysis import TextureParams, analyze_features
    from installation.texture.features import frame_features
    clip = load_clip(str(fixture_clips["pendulum"]))
    a = analyze_features(frame_features(clip.frames), TextureParams(fps=clip.fps, jump_rate=2))
    show = build_show("pendulum", (160, 120), a, seed=1, crossfade=0)
    frames, reported = [], []
    for _ in range(600):
        show.steps()
        frames.append(show.tracks[0].player.frame)
        reported += show.jumps
    taken = [(0, f, t) for f, t in zip(frames, frames[1:]) if t != f + 1]
    assert reported == taken and len(taken) >= 10
    again = build_show("pendulum", (160, 120), a, seed=2, crossfade=0)
    again.steps()
    assert again.jumps == []
