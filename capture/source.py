"""The one interface every frame source implements.

The base class owns what must be identical everywhere: open/close and the context manager,
deadlines, and the running index and timestamp that stay monotonic even when a backend reconnects
or restarts a file. A backend only implements three hooks: ``_open``, ``_next`` and ``_close``.
"""
from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from capture.errors import EndOfStream
from capture.frame import Frame


@dataclass(frozen=True)
class SourceProperties:
    """What the device actually negotiated, which is not always what was asked for."""

    width: int
    height: int
    fps: float
    pixel_format: str  # e.g. "MJPG" as delivered by the camera, "BGR888i", "file:MJPG"
    device: str  # a human-readable name of the device or file actually opened


class Source(ABC):
    """A camera or file yielding :class:`Frame` objects.

    ``read(timeout)`` returns the next frame or raises ``SourceStalled`` (TimeoutError),
    ``DeviceLost`` (ConnectionResetError) or ``EndOfStream`` (EOFError). A live source that lost
    its device keeps reconnecting, so the caller simply keeps reading.
    """

    spec: str = ""  # the spec string it was opened from, recorded into a clip's metadata

    def __init__(self, *, clock: Callable[[], float] = time.monotonic):
        self._clock = clock
        self._properties: SourceProperties | None = None
        self._index = 0
        self._last_timestamp = float("-inf")

    # -- hooks for backends -------------------------------------------------------------------
    @classmethod
    def problem(cls, argument: str) -> str | None:
        """What this machine lacks for the spec's ``argument`` (a device node, a file), found
        without opening anything; None when nothing is missing. The config's device check asks
        this, so each backend alone knows what it needs."""
        return None

    @abstractmethod
    def _open(self) -> SourceProperties:
        """Connect to the device or file; raise SourceNotFound/DeviceUnavailable on failure."""

    @abstractmethod
    def _next(self, deadline: float) -> tuple:
        """Return (BGR image, arrival time on ``self._clock``) before ``deadline`` or raise; a
        source that measures depth returns (image, arrival, HxW uint16 depth in mm)."""

    @abstractmethod
    def _close(self) -> None:
        """Release the device; must not raise."""

    # -- public interface ---------------------------------------------------------------------
    @property
    def properties(self) -> SourceProperties:
        if self._properties is None:
            raise RuntimeError(f"{self!r} is not open; call open() or use it in a with block")
        return self._properties

    @property
    def is_open(self) -> bool:
        return self._properties is not None

    def open(self) -> "Source":
        if self._properties is None:
            self._properties = self._open()
        return self

    def read(self, timeout: float = 1.0) -> Frame:
        """The next frame, waiting at most ``timeout`` seconds."""
        if self._properties is None:
            raise RuntimeError(f"{self!r} is not open; call open() first")
        image, arrival, *depth = self._next(self._clock() + timeout)
        # A backend clock can step back across a reconnect; the frame's timestamp never does.
        timestamp = arrival if arrival > self._last_timestamp else self._last_timestamp + 1e-6
        frame = Frame(index=self._index, timestamp=timestamp, image=image,
                      depth=depth[0] if depth else None)
        self._index += 1
        self._last_timestamp = timestamp
        return frame

    def frames(self, timeout: float = 1.0) -> Iterator[Frame]:
        """Every frame until the source ends; stalls and losses propagate to the caller."""
        while True:
            try:
                yield self.read(timeout)
            except EndOfStream:
                return

    def close(self) -> None:
        if self._properties is not None:
            self._properties = None
            self._close()

    def __enter__(self) -> "Source":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.spec or '?'}>"
