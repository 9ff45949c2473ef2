"""The systemd watchdog protocol, the board's copy of logged problems, the recent frame rate."""
from __future__ import annotations

import logging
import socket

import pytest

from installation.runtime.ops.watchdog import SystemdNotifier
from installation.runtime.remote.board import BoardLogHandler, RecentRate, StatusBoard


@pytest.fixture
def systemd(tmp_path):
    """A stand-in for systemd's notify socket."""
    path = str(tmp_path / "notify")
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(path)
    sock.settimeout(2.0)
    yield path, sock
    sock.close()


def received(sock) -> list[str]:
    out = []
    sock.setblocking(False)
    try:
        while True:
            out.append(sock.recv(4096).decode())
    except BlockingIOError:
        return out


def test_the_notifier_speaks_sd_notify(systemd):
    path, sock = systemd
    n = SystemdNotifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "30000000"})
    assert n.enabled and n.interval == 15.0  # ping at half the watchdog period
    n.ready()
    n.alive()
    n.status("attract: clip 3\nmore")
    n.stopping()
    n.close()
    assert received(sock) == ["READY=1", "WATCHDOG=1", "STATUS=attract: clip 3 more",
                              "STOPPING=1"]


def test_without_systemd_the_notifier_does_nothing():
    n = SystemdNotifier({})
    assert not n.enabled and n.interval is None
    n.ready()
    n.alive()  # no socket, no error


def test_a_vanished_socket_is_logged_not_raised(systemd, caplog):
    path, sock = systemd
    n = SystemdNotifier({"NOTIFY_SOCKET": path})
    sock.close()
    import os
    os.remove(path)
    n.alive()
    assert "sd_notify WATCHDOG failed" in caplog.text


def test_warnings_anywhere_reach_the_status_page():
    board = StatusBoard()
    handler = BoardLogHandler(board)
    logger = logging.getLogger("installation.runtime.parts.camera")
    logger.addHandler(handler)
    try:
        logger.info("camera open")  # not a problem
        logger.warning("camera %s stalled: no frame for 1 s", "v4l2:0")
        logging.getLogger("installation.runtime.parts.supervisor").error(
            "capture crashed", extra={"part": "capture"})
    finally:
        logger.removeHandler(handler)
    errors = board.snapshot()["recent_errors"]
    assert [(e["part"], e["message"]) for e in errors] == [
        ("camera", "camera v4l2:0 stalled: no frame for 1 s")]
    logging.getLogger("installation.runtime.parts.supervisor").addHandler(handler)
    try:
        logging.getLogger("installation.runtime.parts.supervisor").error("capture crashed",
                                                              extra={"part": "capture"})
    finally:
        logging.getLogger("installation.runtime.parts.supervisor").removeHandler(handler)
    assert board.snapshot()["recent_errors"][-1]["part"] == "capture"


def test_the_frame_rate_is_recent_not_since_start():
    rate = RecentRate(window=5.0)
    t, frames = 0.0, 0
    for _ in range(100):  # 100 s at 30 fps
        t, frames = t + 1.0, frames + 30
        rate.update(t, frames)
    for _ in range(10):  # then 10 s at 10 fps
        t, frames = t + 1.0, frames + 10
        fps = rate.update(t, frames)
    assert fps == pytest.approx(10.0)  # the average since start would say about 28


@pytest.mark.realtime  # the loop feeds the watchdog once a second of the wall clock
def test_the_gallery_feeds_the_watchdog_and_reports_warnings(tmp_path, fixture_clips, systemd,
                                                            monkeypatch):
    from installation.runtime.gallery import Gallery
    from runtime_helpers import gallery_config

    path, sock = systemd
    monkeypatch.setenv("NOTIFY_SOCKET", path)
    monkeypatch.setenv("WATCHDOG_USEC", "10000000")
    missing = tmp_path / "gone.avi"  # a camera that is not there: a warning, on the status page
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}")
    cfg = cfg.model_copy(update={"camera": cfg.camera.model_copy(
        update={"source": f"replay:{missing}"})})
    gallery = Gallery(cfg, seconds=3.5)
    assert gallery.run() == 0
    messages = received(sock)
    assert messages[0] == "READY=1" and messages[-1] == "STOPPING=1"
    assert messages.count("WATCHDOG=1") >= 3  # once a second from the drawing loop
    assert any(m.startswith("STATUS=attract") for m in messages)
    errors = gallery.board.snapshot()["recent_errors"]
    assert any(e["part"] == "capture" and "gone.avi" in e["message"] for e in errors), errors
