"""OSC input against hostile datagrams on a real UDP socket: a bundle nested 2,000 deep, a
handler that fails, a reader thread that dies. Each bad datagram is counted and dropped (said
once in the log), the next good message is still handled, and the reader is a supervised part:
the page shows it, a dead one is shown failed and restarted."""
from __future__ import annotations

import socket
import struct

import pytest
from pythonosc.osc_message_builder import OscMessageBuilder

from installation.controllers import Steering
from installation.runtime.parts.supervisor import Supervisor
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.osc import OscInput, OscLink
from web_helpers import wait_for


def message(address: str, *args) -> bytes:
    builder = OscMessageBuilder(address)
    for arg in args:
        builder.add_arg(arg)
    return builder.build().dgram


def nested_bundle(depth: int, inner: bytes) -> bytes:
    """``inner`` in a bundle in a bundle ... ``depth`` deep (20 bytes a level)."""
    for _ in range(depth):
        inner = b"#bundle\x00" + struct.pack(">Q", 1) + struct.pack(">i", len(inner)) + inner
    return inner


@pytest.fixture
def reader():
    board = StatusBoard()
    board.controls.attached = True
    osc_in = OscInput("127.0.0.1:0", [], board, zones=4)
    yield osc_in, board
    osc_in.close()


def send(osc_in: OscInput, *datagrams: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        for data in datagrams:
            raw.sendto(data, osc_in.address)


def test_a_bundle_nested_2000_deep_is_dropped_and_the_next_message_is_handled(reader, caplog):
    osc_in, board = reader
    deep = nested_bundle(2000, message("/vt/next"))
    assert 39_000 < len(deep) < 65_000  # one datagram of about 40 KB
    send(osc_in, deep, deep, message("/vt/stick", 0.5, -0.25))
    wait_for(lambda: osc_in.counts["received"] == 1, 30, what="the message after the bundles")
    assert osc_in.counts["malformed"] == 2 and osc_in.alive
    assert osc_in.steer(Steering()).vector == (0.5, -0.25)
    assert board.page_info()["osc"]["malformed"] == 2
    said = [r for r in caplog.records if r.name == "installation.runtime.remote.osc"
            and "dropped" in r.getMessage()]
    assert len(said) == 1 and "RecursionError" in said[0].getMessage()  # once, not per datagram
    assert not any(r.exc_info for r in caplog.records)


def test_a_handler_that_fails_is_counted_and_reading_goes_on(reader, monkeypatch):
    osc_in, _ = reader

    def broken(args):
        raise RuntimeError("a bug in a handler")
    monkeypatch.setitem(osc_in._handlers, "/vt/next", broken)
    send(osc_in, message("/vt/next"), message("/vt/trigger", 0.5))
    wait_for(lambda: osc_in.counts["received"] == 2, 30, what="both messages read")
    assert osc_in.counts["malformed"] == 1 and osc_in.alive
    assert osc_in.steer(Steering()).jump_rate == 0.5


class FailingOnce:
    """The reader's socket, whose next receive fails as a dead network interface would."""

    def __init__(self, sock):
        self.sock, self.failed = sock, False

    def recvfrom(self, size):
        if not self.failed:
            self.failed = True
            raise OSError("recvfrom failed (simulated)")
        return self.sock.recvfrom(size)

    def __getattr__(self, name):
        return getattr(self.sock, name)


def test_a_dead_reader_is_shown_failed_and_restarted_by_the_supervisor():
    board = StatusBoard()
    link = OscLink(type("S", (), {"listen": "127.0.0.1:0", "allow": [], "send": []})(),
                   board, zones=4, start=False)
    osc_in = link.input
    assert link.parts == [osc_in] and not osc_in.alive  # the supervisor starts it
    real = osc_in.sock
    osc_in.sock = FailingOnce(real)
    restarted = []
    supervisor = Supervisor(link.parts, stall_after=5, backoff_max=0.1,
                            on_restart=lambda part, why: restarted.append((part.name, why)))
    try:
        supervisor.start()
        wait_for(lambda: osc_in.failed and not osc_in.alive, 30, what="the reader to die")
        assert "simulated" in osc_in.last_error

        def check():
            supervisor.check()
            return restarted
        wait_for(check, 30, every=0.05, what="the restart")
        assert restarted[0][0] == "osc"
        send(osc_in, message("/vt/trigger", 0.25))
        wait_for(lambda: osc_in.counts["received"] == 1, 30, what="a message after the restart")
        assert osc_in.alive and osc_in.restarts == 1
    finally:
        supervisor.stop()
        osc_in.sock = real
        link.close()
    assert not osc_in.alive and osc_in.paused  # closed on purpose: not restarted


def test_the_gallery_reports_the_osc_part(tmp_path, fixture_clips):
    from installation.runtime.gallery import Gallery
    from runtime_helpers import gallery_config

    config = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                            osc='listen = "127.0.0.1:0"')
    seen = {}

    def after_frames(gallery):
        osc_in = gallery.parts.osc.input
        if gallery.frames_drawn == 5:
            send(osc_in, nested_bundle(2000, message("/vt/next")), message("/vt/trigger", 1.0))
        state = gallery.board.snapshot()["parts"].get("osc", {}).get("state")
        if state and osc_in.counts["received"]:
            seen.update(state=state, counts=dict(osc_in.counts))
            gallery.stop_requested.set()
        elif gallery.frames_drawn > 3000:
            gallery.stop_requested.set()

    gallery = Gallery(config, pace=True, on_frame=after_frames)
    assert gallery.run() == 0
    assert seen["state"] == "running" and seen["counts"]["malformed"] == 1, seen
