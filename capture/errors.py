"""Errors of the capture package, each a subclass of the builtin a caller already catches.

PyAV style: a caller writes ``except TimeoutError`` or ``except ConnectionResetError`` and never
imports us to handle a device. Every message says what happened and what to do about it.
"""
from __future__ import annotations

import errno


class SourceNotFound(FileNotFoundError):
    """The named device or file does not exist (nothing plugged in, wrong name or path)."""


class DeviceUnavailable(ConnectionRefusedError):
    """The device exists but cannot be opened (busy in another program, not a capture node)."""


class DeviceLost(ConnectionResetError):
    """An open device went away; the source keeps reconnecting in the background."""


class SourceStalled(TimeoutError):
    """No new frame arrived before the deadline."""


class EndOfStream(EOFError):
    """A finite source (a file played once) has delivered its last frame."""


class UnknownBackend(ValueError):
    """The spec names a backend nobody registered (a typo, or a missing ``scheme:``)."""


class BackendNotInstalled(ImportError, ValueError):
    """The backend exists but a package it needs is missing (imageio's distinction).

    Also a ValueError so that a command line reports it in one line like any other bad input.
    """


class DiskFull(OSError):
    """The store ran out of space; the recording was stopped and the library left valid."""

    def __init__(self, message: str):
        super().__init__(errno.ENOSPC, message)

    def __str__(self) -> str:
        return self.strerror
