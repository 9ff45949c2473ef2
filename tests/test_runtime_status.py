"""The status endpoint over a real socket (JSON, Prometheus text, the token) and the logs."""
from __future__ import annotations

import json
import logging
import re
import threading
import urllib.error
import urllib.request

import pytest

from installation.runtime.config import parse_config
from installation.runtime.ops.logs import setup_logging, shutdown_logging
from installation.runtime.remote.board import RECENT_ERRORS, StatusBoard
from installation.runtime.remote.web_server import StatusServer

TOKEN = "0123456789abcdef-token"
SAMPLE = re.compile(r'^([a-zA-Z_:][a-zA-Z0-9_:]*)'
                    r'(\{([a-zA-Z_][a-zA-Z0-9_]*="(\\.|[^"\\])*",?)*\})? '
                    r'(-?[0-9.e+-]+|NaN|[+-]Inf)$')


def get(url: str, token: str | None = None) -> tuple[int, str, str]:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=5) as r:
            return r.status, r.headers["Content-Type"], r.read().decode()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.headers["Content-Type"], exc.read().decode()


@pytest.fixture
def board():
    t = [100.0]
    b = StatusBoard(clock=lambda: t[0])
    t[0] = 112.5
    b.update(fps=29.97, clip="2024-06-03T10-00-00", regions=(1, 2), state="attract", open=True)
    b.update(dropped_frames=3, frames_rendered=300)  # absolute, as the output counts them
    b.count("dropped_frames")
    b.count("clips_recorded")
    b.set_device("camera", "ok", "v4l2:/dev/video0")
    b.set_device("controller", "missing")
    b.set_part("capture", "running")
    b.record_restart("capture")
    b.record_error("capture", 'camera "front" stalled')
    return b


def test_status_json_on_an_ephemeral_port(board):
    with StatusServer(board, "127.0.0.1:0") as server:
        host, port = server.address
        assert host == "127.0.0.1" and port > 0
        code, kind, body = get(server.url + "/status")
    assert code == 200 and kind == "application/json"
    status = json.loads(body)
    assert status["uptime_seconds"] == 12.5 and status["fps"] == 29.97
    assert status["dropped_frames"] == 4 and status["counters"]["clips_recorded"] == 1
    assert status["counters"]["frames_rendered"] == 300 and status["state"] == "attract"
    assert status["clip"] == "2024-06-03T10-00-00" and status["regions"] == [1, 2]
    assert status["devices"]["camera"]["state"] == "ok"
    assert status["devices"]["controller"]["state"] == "missing"
    assert status["parts"]["capture"] == {"state": "running", "restarts": 1,
                                          "since": status["parts"]["capture"]["since"]}
    error = status["recent_errors"][0]
    assert error["part"] == "capture" and "stalled" in error["message"] and "T" in error["time"]


def test_metrics_are_prometheus_text(board):
    with StatusServer(board, "127.0.0.1:0") as server:
        code, kind, body = get(server.url + "/metrics")
    assert code == 200 and kind.startswith("text/plain; version=0.0.4")
    samples, typed = {}, {}
    for line in body.splitlines():
        if line.startswith("# TYPE "):
            _, _, name, kind = line.split(" ")
            typed[name] = kind
        elif not line.startswith("# HELP "):
            match = SAMPLE.match(line)
            assert match, f"not a sample line: {line!r}"
            assert match[1] in typed
            samples[line.rsplit(" ", 1)[0]] = float(line.rsplit(" ", 1)[1])
    assert samples["installation_uptime_seconds"] == 12.5
    assert samples["installation_fps"] == 29.97
    assert samples["installation_dropped_frames_total"] == 4
    assert samples["installation_clips_recorded_total"] == 1
    assert samples["installation_errors_total"] == 1
    assert samples['installation_part_restarts_total{part="capture"}'] == 1
    assert samples['installation_device_up{device="controller"}'] == 0
    assert all(typed[n] == "counter" for n in typed if n.endswith("_total"))


def test_a_token_is_required_when_configured(board):
    with StatusServer(board, "127.0.0.1:0", token=TOKEN) as server:
        assert get(server.url + "/status")[0] == 401
        assert get(server.url + "/metrics", "wrong-token")[0] == 401
        assert get(server.url + "/status", TOKEN)[0] == 200
        assert get(server.url + "/metrics", TOKEN)[0] == 200
        assert get(server.url + "/nothing", TOKEN)[0] == 404


def test_off_loopback_the_token_is_required(board):
    with pytest.raises(ValueError, match="token"):
        StatusServer(board, "0.0.0.0:0")
    config = parse_config(f"[status]\nlisten = '0.0.0.0:0'\ntoken = '{TOKEN}'", "g")
    with StatusServer(board, config.status.listen, config.status.token) as server:
        port = server.address[1]
        assert get(f"http://127.0.0.1:{port}/status")[0] == 401
        assert get(f"http://127.0.0.1:{port}/status", TOKEN)[0] == 200


def test_close_releases_the_port(board):
    server = StatusServer(board, "127.0.0.1:0")
    port = server.address[1]
    server.close()
    with StatusServer(board, f"127.0.0.1:{port}") as again:
        assert get(again.url + "/status")[0] == 200


def test_the_board_is_thread_safe_and_keeps_the_last_errors():
    board = StatusBoard()

    def work(k: int) -> None:
        for i in range(500):
            board.count("frames_rendered")
            board.record_error(f"part{k}", f"error {i}")
            board.snapshot()

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    status = board.snapshot()
    assert status["counters"]["frames_rendered"] == 2000 and status["errors_total"] == 2000
    assert len(status["recent_errors"]) == RECENT_ERRORS
    with pytest.raises(TypeError):
        board.update(fsp=30.0)
    with pytest.raises(TypeError):
        board.update(clip=3)
    with pytest.raises(KeyError):
        board.count("clips_recoded")


# --- logs ----------------------------------------------------------------------------------

@pytest.fixture
def logging_config(tmp_path):
    level = logging.getLogger().level
    yield parse_config(f"[logging]\npath = '{tmp_path}/logs/run.log'\nmax_bytes = 4096\n"
                       "backups = 2\nlevel = 'debug'", "g").logging
    logging.getLogger().setLevel(level)


def test_logs_are_json_lines_and_rotate(logging_config):
    handlers = setup_logging(logging_config, console=False)
    try:
        log = logging.getLogger("installation.test")
        for i in range(200):
            log.info("frame %d shown", i, extra={"clip": "c1", "frame": i})
        try:
            raise RuntimeError("boom")
        except RuntimeError:
            log.exception("it failed")
    finally:
        shutdown_logging(handlers)
    folder = logging_config.path.parent
    assert sorted(p.name for p in folder.iterdir()) == ["run.log", "run.log.1", "run.log.2"]
    for path in folder.iterdir():
        assert path.stat().st_size <= 4096
        for line in path.read_text().splitlines():
            entry = json.loads(line)
            assert {"time", "level", "logger", "message"} <= set(entry)
    last = [json.loads(line) for line in logging_config.path.read_text().splitlines()]
    assert last[-2]["message"] == "frame 199 shown" and last[-2]["frame"] == 199
    assert last[-2]["clip"] == "c1" and last[-2]["logger"] == "installation.test"
    assert last[-1]["level"] == "error" and "RuntimeError: boom" in last[-1]["exc"]


def test_setup_is_idempotent_and_the_console_is_short(logging_config, capsys):
    first = setup_logging(logging_config)
    second = setup_logging(logging_config)
    try:
        root = logging.getLogger()
        assert len(second) == 2 and not any(h in root.handlers for h in first)
        assert sum(h in root.handlers for h in second) == 2
        logging.getLogger("installation.capture").warning("camera lost", extra={"spec": "v4l2:0"})
    finally:
        shutdown_logging(second)
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert re.fullmatch(r"\d\d:\d\d:\d\d WARNING installation.capture: "
                        r"camera lost \(spec=v4l2:0\)", line)
