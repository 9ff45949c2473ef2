"""Errors of the capture package: :class:`CaptureError` is the root, and each error is also the
builtin a caller already catches.

PyAV style: a caller writes ``except TimeoutError`` or ``except ConnectionResetError`` and never
imports us to handle a device. Every message says what happened and what to do about it; the
command line prints any CaptureError as one line.
"""
from __future__ import annotations

import errno


class CaptureError(Exception):
    """The root of the capture package's errors."""


class SourceNotFound(CaptureError, FileNotFoundError):
    """The named device or file does not exist (nothing plugged in, wrong name or path)."""


class DeviceUnavailable(CaptureError, ConnectionRefusedError):
    """The device exists but cannot be opened (busy in another program, not a capture node)."""


class DeviceLost(CaptureError, ConnectionResetError):
    """An open device went away; the source keeps reconnecting in the background."""


class SourceStalled(CaptureError, TimeoutError):
    """No new frame arrived before the deadline."""


class EndOfStream(CaptureError, EOFError):
    """A finite source (a file played once) has delivered its last frame."""


class UnknownBackend(CaptureError, ValueError):
    """The spec names a backend nobody registered (a typo, or a missing ``scheme:``)."""


class BackendNotInstalled(CaptureError, ImportError, ValueError):
    """The backend exists but a package it needs is missing (imageio's distinction).

    Also a ValueError so that a command line reports it in one line like any other bad input.
    """


class DiskFull(CaptureError, OSError):
    """The store ran out of space; the recording was stopped and the library left valid."""

    def __init__(self, message: str):
        super().__init__(errno.ENOSPC, message)

    def __str__(self) -> str:
        return self.strerror
