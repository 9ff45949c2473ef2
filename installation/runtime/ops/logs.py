"""Logs for weeks of unattended running: JSON lines on disk, short lines on the console.

The file is for machines (``jq``, a log shipper): one JSON object per line with ``time``,
``level``, ``logger``, ``message``, every ``extra=`` field the caller passed, and ``exc`` with
the traceback when there is one. It rotates by size, so the disk stays bounded however long the
installation runs. The console (stderr, which systemd puts in the journal) gets one short
human-readable line per record. :func:`setup_logging` installs both on the root logger and is
idempotent: a second call replaces the handlers of the first instead of adding more.

A log that cannot be written (a full disk, a removed folder) must not stop the show nor flood
the console: :class:`DurableFileHandler` says so in one line on stderr, drops file records while
it lasts (the console still has them), retries at most once a second, and when the file takes
writes again cuts the torn last line and notes how many records it lost.
"""
from __future__ import annotations

import datetime as dt
import json
import logging
import logging.handlers
import os
import sys
import time
from typing import Callable

from installation.runtime.config import LoggingSection

# attributes every LogRecord has; anything else on a record came from ``extra=``
_STANDARD = set(vars(logging.LogRecord("", 0, "", 0, "", (), None))) | {"message", "asctime"}
_MARK = "_installation_runtime"  # set on the handlers we install, so a second call finds them


def _extras(record: logging.LogRecord) -> dict:
    return {k: v for k, v in vars(record).items() if k not in _STANDARD and not k.startswith("_")}


class JsonLinesFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        entry = {"time": dt.datetime.fromtimestamp(record.created).astimezone()
                 .isoformat(timespec="milliseconds"),
                 "level": record.levelname.lower(), "logger": record.name,
                 "message": record.getMessage(), **_extras(record)}
        if record.exc_info:
            entry["exc"] = self.formatException(record.exc_info)
        return json.dumps(entry, default=str, ensure_ascii=False)


class ConsoleFormatter(logging.Formatter):
    """``18:03:19 WARNING capture: camera lost (spec=v4l2:0)``."""

    def format(self, record: logging.LogRecord) -> str:
        when = dt.datetime.fromtimestamp(record.created).strftime("%H:%M:%S")
        extras = ", ".join(f"{k}={v}" for k, v in _extras(record).items())
        line = f"{when} {record.levelname} {record.name}: {record.getMessage()}"
        line += f" ({extras})" if extras else ""
        if record.exc_info:
            line += "\n" + self.formatException(record.exc_info)
        return line


class DurableFileHandler(logging.handlers.RotatingFileHandler):
    """A rotating JSON-lines file that degrades instead of raising when it cannot be written.

    The stock handler prints a "Logging error" traceback for every record on a full disk, and
    its close raises on the buffered line it could not write. Here an ``OSError`` closes the
    file (losing the record), and records are dropped and counted until ``retry`` seconds have
    passed on ``clock``; the next record then reopens the file. The console line about it comes
    at most once per ``notice_every`` seconds, however often the disk fills and empties.
    """

    retry = 1.0
    notice_every = 60.0

    def __init__(self, path, max_bytes: int, backups: int,
                 clock: Callable[[], float] = time.monotonic):
        super().__init__(path, maxBytes=max_bytes, backupCount=backups, encoding="utf-8",
                         delay=True)
        self.clock = clock
        self.failing: str | None = None  # why the file cannot be written, while it cannot
        self.lost = 0  # records not written since it could not be
        self._retry_at = 0.0
        self._said_at: float | None = None
        self._said_failure = False

    def emit(self, record: logging.LogRecord) -> None:
        if self.failing is not None and self.clock() < self._retry_at:
            self.lost += 1
            return
        lost = None  # set once the note of the records lost is written
        try:
            if self.failing is not None:
                _cut_torn_line(self.baseFilename)
            if self.shouldRollover(record):
                self.doRollover()
            if self.stream is None:
                self.stream = self._open()
            if self.failing is not None:
                self._write(self._record(logging.WARNING, "%d log records were not written "
                                         "here (%s)", self.lost, self.failing))
                lost, self.lost = self.lost, 0
            self._write(record)
        except RecursionError:
            raise
        except OSError as error:
            self._fail(error)
        except Exception:
            self.handleError(record)  # a record that cannot be formatted: the stock report
        else:
            if lost is not None:
                self._resumed(lost)

    def flush(self) -> None:
        try:
            super().flush()
        except OSError as error:
            self._fail(error)

    def close(self) -> None:
        try:
            super().close()
        except OSError:  # a last line the disk refused: lost, and the file is closed anyway
            pass

    def _write(self, record: logging.LogRecord) -> None:
        self.stream.write(self.format(record) + self.terminator)
        self.stream.flush()

    def _fail(self, error: OSError) -> None:
        stream, self.stream = self.stream, None
        if stream is not None:
            try:
                stream.close()  # its raw file closes even when the flush of the buffer fails
            except OSError:
                pass
        self.lost += 1
        self._retry_at = self.clock() + self.retry
        if self.failing is None:
            self.failing = error.strerror or str(error)
            now = self.clock()
            self._said_failure = self._said_at is None or now - self._said_at >= self.notice_every
            if self._said_failure:
                self._said_at = now
                self._say(f"log file {self.baseFilename} cannot be written ({self.failing}); "
                          "its records go to the console only until it can")

    def _resumed(self, lost: int) -> None:
        if self._said_failure:
            self._say(f"log file {self.baseFilename} is written again ({lost} records lost)")
        self.failing = None

    def _record(self, level: int, message: str, *args) -> logging.LogRecord:
        return logging.LogRecord("installation.logs", level, __file__, 0, message, args, None)

    def _say(self, message: str) -> None:
        try:
            print(ConsoleFormatter().format(self._record(logging.WARNING, "%s", message)),
                  file=sys.stderr, flush=True)
        except (OSError, ValueError):  # no console either: nothing left to tell
            pass


def _cut_torn_line(path: str, chunk: int = 65536) -> None:
    """Truncate a regular file after its last newline: the line a full disk cut short goes, so
    every line of the file parses. Truncating needs no free space."""
    if not os.path.isfile(path):
        return
    with open(path, "rb+") as file:
        end = file.seek(0, os.SEEK_END)
        position = end
        while position > 0:
            start = max(0, position - chunk)
            file.seek(start)
            newline = file.read(position - start).rfind(b"\n")
            if newline >= 0:
                if start + newline + 1 < end:
                    file.truncate(start + newline + 1)
                return
            position = start
        file.truncate(0)


def setup_logging(section: LoggingSection, console: bool = True) -> list[logging.Handler]:
    """Install the JSON-lines file handler (and the console one) on the root logger at the
    configured level; return them, for :func:`shutdown_logging`."""
    root = logging.getLogger()
    shutdown_logging([h for h in root.handlers if getattr(h, _MARK, False)])
    section.path.parent.mkdir(parents=True, exist_ok=True)
    file_handler = DurableFileHandler(section.path, section.max_bytes, section.backups)
    file_handler.setFormatter(JsonLinesFormatter())
    handlers: list[logging.Handler] = [file_handler]
    if console:
        stream = logging.StreamHandler(sys.stderr)
        stream.setFormatter(ConsoleFormatter())
        handlers.append(stream)
    for handler in handlers:
        setattr(handler, _MARK, True)
        root.addHandler(handler)
    root.setLevel(section.level.upper())
    return handlers


def shutdown_logging(handlers: list[logging.Handler]) -> None:
    """Take the handlers off the root logger, flush and close them (the file is complete).
    Never raises: a console or file that cannot take its last line is closed all the same."""
    root = logging.getLogger()
    for handler in handlers:
        root.removeHandler(handler)
        try:
            handler.close()
        except (OSError, ValueError):
            pass
