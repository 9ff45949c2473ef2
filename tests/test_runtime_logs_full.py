"""The gallery's log on a disk that fills: one console line, not a traceback a record; the show
goes on, the file takes lines again when space returns, and closing it never raises."""
from __future__ import annotations

import json
import logging

import pytest

from fake_clock import FakeClock
from installation.runtime.ops.logs import DurableFileHandler, JsonLinesFormatter, shutdown_logging
from tests.disk_helpers import Disk


@pytest.fixture
def logger():
    log = logging.getLogger("installation.test_logs_full")
    log.propagate, level = False, log.level
    log.setLevel(logging.INFO)
    yield log
    log.handlers.clear()
    log.propagate = True
    log.setLevel(level)


def attach(log, handler):
    handler.setFormatter(JsonLinesFormatter())
    log.addHandler(handler)
    return handler


def test_a_log_on_dev_full_says_so_once_and_closes_quietly(logger, capsys):
    """/dev/full refuses every write with the kernel's own ENOSPC, at the flush, as a full disk
    does: the stock handler printed a "Logging error" traceback for each record and raised at
    close on the line still buffered."""
    clock = FakeClock(0.0)
    handler = attach(logger, DurableFileHandler("/dev/full", 4096, 2, clock=clock))
    for i in range(40):
        logger.info("frame %d shown", i)
        clock.now += 0.4  # a retry about every third record, each refused again
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "log file /dev/full cannot be written (No space left on device)" in err
    assert "Traceback" not in err and "Logging error" not in err
    assert handler.lost == 40 and handler.failing == "No space left on device"
    shutdown_logging([handler])
    handler.close()  # twice, as the interpreter's own logging.shutdown does at exit
    assert capsys.readouterr().err == ""


def test_the_log_resumes_whole_lines_when_space_returns(logger, tmp_path, capsys):
    clock, disk = FakeClock(0.0), Disk()
    handler = DurableFileHandler(tmp_path / "run.log", 1 << 20, 2, clock=clock)
    handler._builtin_open = disk.open  # the handler's files on the filling disk
    attach(logger, handler)
    for i in range(3):
        logger.info("frame %d shown", i)
    disk.room = 40  # the next line is cut after 40 bytes
    for i in range(3, 10):
        logger.info("frame %d shown", i)
        clock.now += 0.3
    assert handler.lost == 7
    disk.room, disk.full = None, False  # space again
    clock.now += 1.0
    logger.info("back")
    lines = [json.loads(line) for line in (tmp_path / "run.log").read_text().splitlines()]
    assert [entry["message"] for entry in lines] == [
        "frame 0 shown", "frame 1 shown", "frame 2 shown",
        "7 log records were not written here (No space left on device)", "back"]
    said = capsys.readouterr().err.splitlines()
    assert len(said) == 2 and "cannot be written (No space left on device)" in said[0]
    assert said[1].endswith("run.log is written again (7 records lost)")

    # filling again within the minute: the file still notes it, the console is not told again
    disk.full = True
    logger.info("lost")
    disk.full = False
    clock.now += 1.0
    logger.info("back again")
    assert capsys.readouterr().err == ""
    messages = [json.loads(line)["message"]
                for line in (tmp_path / "run.log").read_text().splitlines()]
    assert messages[-2:] == ["1 log records were not written here (No space left on device)",
                             "back again"]
    # a minute after the last word on it, a full disk is told again
    clock.now += 60.0
    disk.full = True
    logger.info("lost")
    assert "cannot be written" in capsys.readouterr().err
    shutdown_logging([handler])
