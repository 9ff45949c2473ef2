"""The status endpoint under hostile clients: a capped number of connections, a deadline for each
request, and startup failures that name the key to fix."""
from __future__ import annotations

import json
import socket
import threading
import time
import urllib.request

import pytest

from helpers import wait_for
from installation.runtime.remote import web_server
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.web_server import MAX_CONNECTIONS, PER_CLIENT, StatusServer


def get(url: str) -> dict:
    with urllib.request.urlopen(url + "/status", timeout=10) as answer:
        return json.loads(answer.read())


def connect(address) -> socket.socket:
    sock = socket.create_connection(address, timeout=10)
    sock.sendall(b"GET /status HTTP/1.1\r\n")  # and then nothing more: a slow client
    return sock


def closed_by_server(sock: socket.socket) -> bool:
    """The server closed the connection without answering."""
    try:
        return sock.recv(1024) == b""
    except ConnectionResetError:
        return True


def test_connections_beyond_the_cap_are_closed_and_threads_stay_bounded():
    with StatusServer(StatusBoard(), "127.0.0.1:0") as server:
        before = threading.active_count()
        slow = [connect(server.address) for _ in range(MAX_CONNECTIONS)]
        # until the server holds what one address may (the rest it closed at once)
        wait_for(lambda: sum(server.clients().values()) >= min(MAX_CONNECTIONS, PER_CLIENT),
                 seconds=10, every=0.02, what="the slow clients taken")
        extra = [connect(server.address) for _ in range(3 * MAX_CONNECTIONS)]
        assert all(closed_by_server(s) for s in extra)
        assert threading.active_count() <= before + MAX_CONNECTIONS
        for s in slow + extra:
            s.close()
        def serves() -> bool:  # the slots come back as the slow clients go
            try:
                return get(server.url)["state"] == "starting"
            except OSError:
                return False
        wait_for(serves, seconds=10, every=0.05, what="the endpoint to serve again")


@pytest.mark.realtime
def test_a_client_dripping_its_headers_is_cut_off_at_the_deadline(monkeypatch):
    monkeypatch.setattr(web_server, "REQUEST_SECONDS", 0.5)
    with StatusServer(StatusBoard(), "127.0.0.1:0") as server:
        sock = connect(server.address)
        sock.settimeout(0.1)
        started, cut = time.monotonic(), False
        while time.monotonic() - started < 20:  # one header byte every 0.1 s, forever
            try:
                sock.sendall(b"X")
                if sock.recv(1024) == b"":
                    cut = True
                    break
            except socket.timeout:
                continue
            except OSError:
                cut = True
                break
        sock.close()
        assert cut, "a client that never finishes its request kept its connection"
        assert get(server.url)["state"] == "starting"  # a whole request in time still works


def test_a_port_in_use_names_the_key():
    with StatusServer(StatusBoard(), "127.0.0.1:0") as server:
        listen = f"127.0.0.1:{server.address[1]}"
        with pytest.raises(ValueError, match=rf'^status.listen = "{listen}": cannot listen there'):
            StatusServer(StatusBoard(), listen)


def test_an_address_that_does_not_resolve_names_the_key():
    with pytest.raises(ValueError, match=r'^status.listen = "no-such-host.invalid:8321": '
                                         r"cannot listen there"):
        StatusServer(StatusBoard(), "no-such-host.invalid:8321", token="x" * 20)
