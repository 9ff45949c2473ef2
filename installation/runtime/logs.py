"""Logs for weeks of unattended running: JSON lines on disk, short lines on the console.

The file is for machines (``jq``, a log shipper): one JSON object per line with ``time``,
``level``, ``logger``, ``message``, every ``extra=`` field the caller passed, and ``exc`` with
the traceback when there is one. It rotates by size, so the disk stays bounded however long the
installation runs. The console (stderr, which systemd puts in the journal) gets one short
human-readable line per record. :func:`setup_logging` installs both on the root logger and is
idempotent: a second call replaces the handlers of the first instead of adding more.
"""
from __future__ import annotations

import datetime as dt
import json
import logging
import logging.handlers
import sys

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


def setup_logging(section: LoggingSection, console: bool = True) -> list[logging.Handler]:
    """Install the JSON-lines file handler (and the console one) on the root logger at the
    configured level; return them, for :func:`shutdown_logging`."""
    root = logging.getLogger()
    shutdown_logging([h for h in root.handlers if getattr(h, _MARK, False)])
    section.path.parent.mkdir(parents=True, exist_ok=True)
    file_handler = logging.handlers.RotatingFileHandler(
        section.path, maxBytes=section.max_bytes, backupCount=section.backups, encoding="utf-8")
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
    """Take the handlers off the root logger, flush and close them (the file is complete)."""
    root = logging.getLogger()
    for handler in handlers:
        root.removeHandler(handler)
        handler.close()
