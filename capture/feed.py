"""Keeping a live device connected, and holding only its newest frame.

Devices in a gallery stall, vanish and come back. ``cv2.VideoCapture.read`` can block forever on an
unplugged camera, so no caller may wait on a device directly. A supervisor thread owns the device:
it runs one reader thread per connection, watches it, abandons it when it stops delivering (the
blocked call returns some day, and that reader then releases its own handle), and reconnects with
exponential backoff. Consumers only ever wait on a condition variable, with a deadline.

The V4L2 and OAK sources share this; each provides a ``connect`` function returning a
:class:`Connection`.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from capture.errors import DeviceLost, SourceStalled


class Connection(Protocol):
    def read(self) -> np.ndarray | tuple[np.ndarray, np.ndarray] | None:
        """Block for the next image (with depth: (image, depth)); None (or an exception) means
        the read failed."""

    def close(self) -> None:
        """Release the device handle."""


class Backoff:
    """Delays of initial, 2x initial, ... up to maximum; reset after a success."""

    def __init__(self, initial: float, maximum: float):
        self.initial, self.maximum = initial, maximum
        self._next = initial

    def next(self) -> float:
        delay = self._next
        self._next = min(self._next * 2, self.maximum)
        return delay

    def reset(self) -> None:
        self._next = self.initial


class LiveFeed:
    """The newest valid frame of a device that is reconnected whenever it misbehaves.

    A frame is valid when it is a uint8 array of exactly ``shape``; anything else counts as a
    failed read, and ``max_failures`` failed reads in a row, or ``stall_timeout`` seconds without a
    valid frame, end the connection. With ``depth=True`` a read is a pair (image, depth), valid
    when the depth is uint16 of the image's height and width too, and :meth:`take` returns
    (image, arrival, depth): a picture never travels without the depth it was paired with.
    """

    def __init__(self, connect: Callable[[], Connection], shape: tuple[int, int, int], *,
                 name: str, depth: bool = False, stall_timeout: float = 2.0, max_failures: int = 5,
                 backoff_initial: float = 0.1, backoff_max: float = 5.0,
                 clock: Callable[[], float] = time.monotonic):
        self._connect = connect
        self._shape = shape
        self._depth = depth
        self._name = name
        self._stall_timeout = stall_timeout
        self._max_failures = max_failures
        self._backoff = Backoff(backoff_initial, backoff_max)
        self._clock = clock
        self._cond = threading.Condition()
        self._stopping = False
        self._image = None  # the newest reading: an image, or (image, depth)
        self._arrival = 0.0
        self._seq = 0  # counts valid frames; consumers remember the last one they took
        self._taken = 0
        self._lost: str | None = None  # why the device is currently not delivering
        self.reconnects = 0
        self.dropped = 0  # frames overwritten before anyone took them
        self._supervisor: threading.Thread | None = None

    def start(self, first: Connection) -> None:
        """Begin reading from an already established first connection."""
        self._supervisor = threading.Thread(target=self._supervise, args=(first,),
                                            name=f"{self._name} supervisor", daemon=True)
        self._supervisor.start()

    def take(self, deadline: float) -> tuple:
        """The newest frame not yet taken, waiting until ``deadline`` (on ``clock``): (image,
        arrival), or (image, arrival, depth) for a feed with depth."""
        with self._cond:
            while self._seq == self._taken:
                remaining = deadline - self._clock()
                if remaining <= 0:
                    if self._lost is not None:
                        raise DeviceLost(f"{self._name}: {self._lost}; reconnecting")
                    raise SourceStalled(f"{self._name}: no frame before the deadline")
                self._cond.wait(min(remaining, 0.05))
            self._taken = self._seq
            if self._depth:
                image, depth = self._image
                return image, self._arrival, depth
            return self._image, self._arrival

    def stop(self, join_timeout: float = 1.0) -> None:
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        if self._supervisor is not None:
            self._supervisor.join(join_timeout)

    # -- threads ------------------------------------------------------------------------------
    def _supervise(self, connection: Connection | None) -> None:
        while not self._stopping:
            if connection is None:
                try:
                    connection = self._connect()
                    self.reconnects += 1
                except Exception as exc:  # any failure to connect means: try again later
                    self._set_lost(f"cannot reconnect ({exc})")
                    self._pause(self._backoff.next())
                    continue
            reader = _Reader(self, connection)
            reader.thread.start()
            connection = None
            reason = reader.watch()
            if self._stopping:
                reader.thread.join(self._stall_timeout)
                break
            self._set_lost(reason)
            self._pause(self._backoff.next())

    def _pause(self, seconds: float) -> None:
        with self._cond:
            end = self._clock() + seconds
            while not self._stopping and self._clock() < end:
                self._cond.wait(min(end - self._clock(), 0.05))

    def _set_lost(self, reason: str) -> None:
        with self._cond:
            self._lost = reason

    def _deliver(self, image: np.ndarray, arrival: float) -> None:
        with self._cond:
            if self._seq != self._taken:
                self.dropped += 1
            self._image, self._arrival = image, arrival
            self._seq += 1
            self._lost = None
            self._cond.notify_all()
        self._backoff.reset()

    def _valid(self, reading) -> bool:
        if self._depth:
            if not (isinstance(reading, tuple) and len(reading) == 2):
                return False
            reading, depth = reading
            if not (isinstance(depth, np.ndarray) and depth.dtype == np.uint16
                    and depth.shape == self._shape[:2]):
                return False
        return (isinstance(reading, np.ndarray) and reading.dtype == np.uint8
                and reading.shape == self._shape)


class _Reader:
    """One connection's reading loop, watched by the supervisor."""

    def __init__(self, feed: LiveFeed, connection: Connection):
        self.feed = feed
        self.connection = connection
        self.abandoned = False
        self.reason = ""
        self.last_progress = feed._clock()
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, name=f"{feed._name} reader",
                                       daemon=True)

    def _run(self) -> None:
        feed = self.feed
        failures = 0
        try:
            while not (feed._stopping or self.abandoned):
                try:
                    image = self.connection.read()
                except Exception as exc:  # a vanished device raises all sorts of things
                    self.reason = f"device error ({type(exc).__name__}: {exc})"
                    return
                if self.abandoned:
                    return
                if feed._valid(image):
                    failures = 0
                    self.last_progress = feed._clock()
                    feed._deliver(image, self.last_progress)
                else:
                    failures += 1
                    if failures >= feed._max_failures:
                        self.reason = f"{failures} failed or malformed reads in a row"
                        return
        finally:
            try:
                self.connection.close()
            finally:
                self.done.set()

    def watch(self) -> str:
        """Wait until the reader ends or stalls; return why the connection is over."""
        feed = self.feed
        while not feed._stopping:
            if self.done.wait(0.02):
                return self.reason or "connection ended"
            if feed._clock() - self.last_progress > feed._stall_timeout:
                self.abandoned = True  # the blocked read releases its handle when it returns
                return f"stalled: no frame for {feed._stall_timeout:g} s"
        return "stopped"
