"""The controller the installation listens to: hot-plug, reading with deadlines, a neutral
state whenever there is no controller.

Why it is built this way (what real game controllers do in the field):

* hidapi's ``read()`` blocks forever unless the device is non-blocking, so every device is
  opened non-blocking and read with ``timeout_ms`` (a deadline), in a background thread for a
  live controller, or synchronously from :meth:`ControllerInput.poll` (offline rendering and
  tests, where the clock is injected and everything must be deterministic).
* An unplug raises ``OSError`` from ``read()``; that is a *disconnect event* and a neutral
  state, never an exception to the caller. While disconnected the source is re-enumerated every
  ``rescan_s`` (0.5 s), so a replugged controller works again well within 2 s. While connected
  the same scan checks that the device is still listed, for backends (libusb) whose ``read()``
  may not raise after an unplug.
* The source's device object is the only thing that touches hardware, so a
  :class:`~installation.controllers.recording.ControllerReplaySource` runs all of this on a
  recording.
"""
from __future__ import annotations

import collections
import logging
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable

from installation.controllers.descriptor import ReportDescriptor
from installation.controllers.hidapi import DeviceInfo, close_quietly, find_controllers
from installation.controllers.parser import parse_descriptor
from installation.controllers.state import ControlState, Normaliser

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ControllerEvent:
    kind: str            # 'connect' or 'disconnect'
    info: DeviceInfo
    t: float             # clock time
    reason: str = ""


class ControllerInput:
    """Reads one game controller (the first one found, or the one at ``path``) from ``source``.

    ``poll()`` returns the current :class:`ControlState`; without :meth:`start` it also does the
    reading (non-blocking, draining what is due), with :meth:`start` a thread does it.
    """

    def __init__(self, source, *, path: bytes | str | None = None,
                 clock: Callable[[], float] = time.monotonic, rescan_s: float = 0.5,
                 read_timeout_ms: int = 20, dead_zone: float = 0.08, unipolar: Iterable[str] = (),
                 max_reports_per_poll: int = 1024,
                 on_event: Callable[[ControllerEvent], None] | None = None) -> None:
        self.source = source
        self.path = path.encode() if isinstance(path, str) else path
        self.clock = clock
        self.rescan_s = rescan_s
        self.read_timeout_ms = read_timeout_ms
        self.dead_zone = dead_zone
        self.unipolar = tuple(unipolar)
        self.max_reports_per_poll = max_reports_per_poll
        self.on_event = on_event
        self._state = ControlState.neutral()
        self._dev = None
        self._info: DeviceInfo | None = None
        self._normaliser: Normaliser | None = None
        self._read_size = 64
        self._last_scan: float | None = None
        self._probe_cache: dict = {}
        self._failed: dict[bytes, str] = {}
        self._events: collections.deque[ControllerEvent] = collections.deque(maxlen=256)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.reports_read = 0
        self.heartbeat = time.monotonic()  # the reader thread's last turn (wall-clock seconds)

    # -- public -----------------------------------------------------------------------------
    @property
    def state(self) -> ControlState:
        return self._state

    @property
    def connected(self) -> DeviceInfo | None:
        """The connected device, or None."""
        return self._info if self._dev is not None else None

    def stalled(self, after: float) -> bool:
        """True when the reader thread died or has not turned for ``after`` seconds (a read
        that hangs in a driver); False when polled inline."""
        if self._thread is None:
            return False
        return not self._thread.is_alive() or time.monotonic() - self.heartbeat > after

    def restart(self) -> None:
        """A fresh reader thread (a hung one is abandoned: it is a daemon) on a fresh device."""
        thread, self._thread = self._thread, None
        self._stop.set()
        if thread is not None:
            thread.join(0.2)
        # the hung thread may still be inside a read on the old device: abandon it unclosed
        # (closing under a read is undefined in hidapi) and let the new thread open it again
        self._dev, self._normaliser, self._state = None, None, ControlState.neutral()
        self._last_scan = None
        self.heartbeat = time.monotonic()
        self._stop = threading.Event()
        self.start()

    @property
    def descriptor(self) -> ReportDescriptor | None:
        return self._normaliser.descriptor if self._normaliser else None

    def poll(self) -> ControlState:
        if self._thread is None:
            self._step(0)
        return self._state

    def drain_events(self) -> list[ControllerEvent]:
        out = []
        while self._events:
            out.append(self._events.popleft())
        return out

    def start(self) -> "ControllerInput":
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="controller-input", daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout: float = 1.0) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout)
            self._thread = None

    def close(self) -> None:
        self.stop()
        self._disconnect("closed", emit=False)

    def __enter__(self) -> "ControllerInput":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- work -------------------------------------------------------------------------------
    def _run(self) -> None:
        stop = self._stop  # restart() gives the next thread its own event
        while not stop.is_set():
            self.heartbeat = time.monotonic()
            try:
                if self._dev is None:
                    self._step(0)
                    stop.wait(0.05)
                else:
                    self._step(self.read_timeout_ms)
            except Exception:   # noqa: BLE001 - the reader thread must outlive any bug in a report
                log.exception("controller input: unexpected error; disconnecting")
                self._disconnect("internal error")
                stop.wait(0.5)

    def _emit(self, kind: str, info: DeviceInfo, reason: str = "") -> None:
        event = ControllerEvent(kind, info, self.clock(), reason)
        self._events.append(event)
        log.info("controller %s: %s %s", kind, info.product or info.path_str, reason)
        if self.on_event is not None:
            try:
                self.on_event(event)
            except Exception:  # noqa: BLE001
                log.exception("controller event handler failed")

    def _enumerate(self) -> list[DeviceInfo] | None:
        try:
            found = find_controllers(self.source, probe_cache=self._probe_cache)
        except OSError as exc:
            log.warning("controller scan failed: %s", exc)
            return None
        if self.path is not None:
            found = [i for i in found if i.path == self.path]
        return found

    def _step(self, block_ms: int) -> None:
        now = self.clock()
        due = self._last_scan is None or now - self._last_scan >= self.rescan_s
        if self._dev is None:
            if not due:
                return
            self._last_scan = now
            self._connect()
            if self._dev is None:
                return
            block_ms = 0              # read what is already due, do not wait on a fresh device
        elif due:
            self._last_scan = now
            found = self._enumerate()
            if found is not None and not any(i.path == self._info.path for i in found):
                self._disconnect("no longer listed")
                return
        try:
            n, timeout = 0, block_ms
            apply = self._normaliser.apply
            while n < self.max_reports_per_poll:
                data = self._dev.read(self._read_size, timeout)
                if not data:
                    break
                apply(bytes(data))
                n, timeout = n + 1, 0
            if n:  # one state for the whole drain, not one per report
                self.reports_read += n
                self._state = self._normaliser.snapshot()
        except OSError as exc:
            self._disconnect(str(exc) or "read error")

    def _connect(self) -> None:
        for info in self._enumerate() or []:
            try:
                dev = self.source.open(info)
            except OSError as exc:
                self._note_failure(info, f"cannot open: {exc}")
                continue
            try:
                dev.set_nonblocking(True)
                descriptor = parse_descriptor(bytes(dev.get_report_descriptor()))
                normaliser = Normaliser(descriptor, dead_zone=self.dead_zone,
                                        unipolar=self.unipolar)
                if not normaliser.is_game_controller:
                    raise ValueError("its reports have no axes, hat or buttons")
            except (OSError, ValueError) as exc:
                self._note_failure(info, str(exc))
                close_quietly(dev)
                continue
            self._dev, self._info, self._normaliser = dev, info, normaliser
            self._read_size = descriptor.read_size
            self._failed.pop(info.path, None)
            self._state = normaliser.state
            self._emit("connect", info)
            return

    def _note_failure(self, info: DeviceInfo, why: str) -> None:
        if self._failed.get(info.path) != why:        # say it once, not every 0.5 s
            log.warning("controller %s (%s): %s", info.path_str, info.product, why)
            self._failed[info.path] = why

    def _disconnect(self, reason: str, emit: bool = True) -> None:
        dev, info = self._dev, self._info
        self._dev, self._normaliser = None, None
        self._state = ControlState.neutral()
        self._last_scan = self.clock()
        if dev is not None:
            close_quietly(dev)
            if emit and info is not None:
                self._emit("disconnect", info, reason)
