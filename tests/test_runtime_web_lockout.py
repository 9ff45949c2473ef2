"""The technician locked out (issue 25): idle connections from other addresses, however many,
never keep the technician on 127.0.0.1 from ``/status``. One address holds at most PER_CLIENT
connections; a full server gives way to a newcomer from an address holding fewer; a connection
that sends no request head is cut at HEAD_SECONDS. (Linux answers on all of 127.0.0.0/8.)"""
from __future__ import annotations

import json
import socket
import time
import urllib.request

import pytest

from installation.runtime.remote import web_server
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.web_server import PER_CLIENT, StatusServer
from web_helpers import wait_for


@pytest.fixture
def server(monkeypatch):
    """Deadlines of a minute, so only the caps, never a deadline, can let the technician in."""
    monkeypatch.setattr(web_server, "HEAD_SECONDS", 60.0)
    monkeypatch.setattr(web_server, "REQUEST_SECONDS", 60.0)
    with StatusServer(StatusBoard(), "127.0.0.1:0") as s:
        yield s


def idle(address, source: str, count: int) -> list[socket.socket]:
    """``count`` connections from ``source`` that send half a request head and then nothing."""
    held = []
    for _ in range(count):
        sock = socket.socket()
        sock.bind((source, 0))
        sock.connect(address)
        sock.sendall(b"GET /status HTTP/1.1\r\n")
        held.append(sock)
    return held


def technician_status(server: StatusServer) -> dict:
    """One request, no retry: refused or closed, it raises."""
    with urllib.request.urlopen(server.url + "/status", timeout=20) as answer:
        return json.loads(answer.read())


def test_idle_connections_from_one_address_leave_room_for_the_technician(server):
    held = idle(server.address, "127.0.0.2", 3 * web_server.MAX_CONNECTIONS)
    try:
        wait_for(lambda: server.clients() == {"127.0.0.2": PER_CLIENT}, 20,
                 what="the server to keep PER_CLIENT of 127.0.0.2's connections")
        started = time.monotonic()
        assert technician_status(server)["state"] == "starting"
        assert time.monotonic() - started < 10  # served at once, not when a deadline fell
        assert server.clients().get("127.0.0.2") == PER_CLIENT  # their share is untouched
    finally:
        for sock in held:
            sock.close()


def test_a_full_server_gives_way_to_the_technician(server):
    sources = [f"127.0.0.{i}" for i in range(2, 2 + web_server.MAX_CONNECTIONS // PER_CLIENT)]
    held = [s for source in sources for s in idle(server.address, source, PER_CLIENT)]
    try:
        wait_for(lambda: server.clients() == dict.fromkeys(sources, PER_CLIENT), 20,
                 what="the server to be full of idle connections")
        assert technician_status(server)["state"] == "starting"
        # the one that gave way was the longest-waiting idle one: the first that was held
        assert held[0].recv(1024) == b""
        wait_for(lambda: server.clients() == {**dict.fromkeys(sources, PER_CLIENT),
                                              sources[0]: PER_CLIENT - 1}, 20,
                 what="the others to be held still, the technician gone")
    finally:
        for sock in held:
            sock.close()


def test_a_connection_that_sends_no_head_is_cut_at_the_head_deadline(monkeypatch):
    monkeypatch.setattr(web_server, "HEAD_SECONDS", 0.2)
    monkeypatch.setattr(web_server, "REQUEST_SECONDS", 60.0)  # the head's own, shorter
    with StatusServer(StatusBoard(), "127.0.0.1:0") as server:
        sock = socket.create_connection(server.address, timeout=20)
        try:
            assert sock.recv(1024) == b""  # closed by the server, no answer
        finally:
            sock.close()
        assert technician_status(server)["state"] == "starting"
