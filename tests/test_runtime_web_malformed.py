"""The status server against malformed requests over a real HTTP connection on loopback: a
token header of bytes that are not UTF-8 is 401 (never 500, never past the guard), a JSON body
8,000 deep is 400, and a stream of bad requests logs one line per kind, no traceback."""
from __future__ import annotations

import logging
import socket

import pytest

from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.web_server import StatusServer
from web_helpers import TOKEN, call


@pytest.fixture
def server():
    board = StatusBoard()
    board.controls.attached = True
    with StatusServer(board, "127.0.0.1:0", token=TOKEN) as srv:
        yield srv


def raw_request(address, data: bytes) -> bytes:
    """The status line of the answer to ``data``, sent as is."""
    with socket.create_connection(address, timeout=20) as sock:
        sock.sendall(data)
        answer = b""
        while b"\r\n" not in answer:
            chunk = sock.recv(4096)
            if not chunk:
                break
            answer += chunk
    return answer.split(b"\r\n", 1)[0]


def test_a_token_header_of_bytes_that_are_not_utf8_is_401(server, caplog):
    for value in (b"Bearer \xff\xfe", b"\xff\xfe", b"Bearer " + TOKEN.encode() + b"\xff"):
        line = raw_request(server.address, b"GET /status HTTP/1.1\r\nHost: x\r\n"
                           b"Authorization: " + value + b"\r\nConnection: close\r\n\r\n")
        assert line.startswith(b"HTTP/1.1 401 "), (value, line)
    assert not any(r.exc_info for r in caplog.records), caplog.text
    assert call(server.url + "/status", token=TOKEN)[0] == 200


def test_a_json_body_8000_deep_is_400(server):
    for body in (b"[" * 8000 + b"]" * 8000, b'{"a":' * 1500 + b"1" + b"}" * 1500):
        assert len(body) <= 16 * 1024  # within the body limit, so the parser sees it
        code, _, answer = call(server.url + "/control/attract", "POST", raw=body, token=TOKEN)
        assert code == 400 and b"not JSON" in answer, (code, answer)


def test_bad_requests_log_one_line_per_kind(server, caplog):
    caplog.set_level(logging.DEBUG, logger="installation.runtime.remote.web_server")
    kinds = {b"GE\x00T / HTTP/1.1\r\nHost: x\r\n\r\n": b"400",  # not a method
             b"GET / HTTP/1.1\r\nHo\x01st: x\r\n\r\n": b"400"}  # not a header name
    for _ in range(5):
        for request, status in kinds.items():
            assert status in raw_request(server.address, request)
        raw_request(server.address, b"GET /status HTTP/1.1\r\nHost: x\r\nAuthorization: "
                    b"Bearer \xff\xfe\r\nConnection: close\r\n\r\n")
    said = [r for r in caplog.records if r.name.startswith("installation.runtime.remote.web_server")
            and "request" in r.getMessage() and "endpoint" not in r.getMessage()]
    assert len(said) == len(kinds), [r.getMessage() for r in said]
    assert all(r.exc_info is None and r.levelno <= logging.WARNING and "\n" not in r.getMessage()
               for r in said), caplog.text
    assert {m for r in said for m in ("BadHttpMethod", "BadHttpMessage") if m in r.getMessage()} \
        == {"BadHttpMethod", "BadHttpMessage"}
    assert not any(r.levelno >= logging.ERROR for r in caplog.records), caplog.text
    assert call(server.url + "/status", token=TOKEN)[0] == 200
