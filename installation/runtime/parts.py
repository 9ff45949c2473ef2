"""Supervised parts: each long-running job is a thread with a heartbeat, restarted on failure.

A part's ``step()`` does one bounded piece of work (read a frame, analyse a batch) and returns;
the thread beats after every step, and a long step beats between its stages. The supervisor
restarts a part whose thread died of an exception or that is stuck, with exponential backoff,
and counts restarts for the status page. A stalled thread cannot be killed in Python: it is
abandoned (it is a daemon) and a fresh one takes over; ``generation`` lets the old one notice
and stop touching shared state if it ever wakes up.

Stuck, not slow: on a weak or busy gallery PC one stage of an analysis (a HiGHS solve, a
distance matrix: native calls that cannot beat from inside) can take many times
``stall_after``, and restarting it only starts the same work again, so a visitor's clip would
never finish. So a part that has not beaten for ``stall_after`` is stuck only if its thread has
not used the CPU either over that time (a read that hangs, a lock never released: the kernel's
count of the thread's CPU time, ``/proc/self/task/TID/stat``, stands still). A part that
computes without a beat for ``busy_limit`` (a step that never ends) is stuck all the same.
Where the kernel does not say (not Linux), the heartbeat alone judges, as before.
"""
from __future__ import annotations

import logging
import os
import threading
import time
from typing import Callable

log = logging.getLogger(__name__)
_TICKS = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
BUSY_LIMIT_FACTOR = 12  # a part computing with no beat for this many stall_after is stuck
MIN_CPU_SHARE = 0.02  # of a core, between two checks: a thread using less is not computing


def thread_cpu_seconds(native_id: int | None) -> float | None:
    """CPU time (user and system) a thread of this process has used, or None where the kernel
    does not say (not Linux, the thread gone)."""
    if native_id is None:
        return None
    try:
        with open(f"/proc/self/task/{native_id}/stat", "rb") as f:
            fields = f.read().rsplit(b")", 1)[1].split()  # the name may hold spaces
        return (int(fields[11]) + int(fields[12])) / _TICKS  # utime, stime
    except (OSError, IndexError, ValueError):
        return None


class PartStopped(BaseException):
    """Raised by :meth:`Part.beat` in a part's own thread once it is asked to stop: a long step
    (an analysis, a clip's preparation) ends at its next beat instead of running on past the
    gallery's shutdown, a daemon thread still inside native code when the process exits. A
    BaseException, so the ``except Exception`` that keeps one bad clip from stopping a part
    does not swallow it."""


class Part:
    """Subclass and implement :meth:`step`; optionally :meth:`setup` and :meth:`teardown`."""

    name = "part"
    idle_sleep = 0.01  # seconds to wait when step() says there was nothing to do

    def __init__(self, clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.heartbeat = self.started = clock()
        self.generation = 0
        self.restarts = 0
        self.last_error: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._failed = False
        self.paused = False  # stopped on purpose (gallery closed): the supervisor leaves it

    # hooks
    def setup(self) -> None:
        """Acquire resources (open a device). Runs in the part's thread; may raise."""

    def step(self) -> bool:
        """One bounded piece of work; return False when there was nothing to do."""
        raise NotImplementedError

    def teardown(self) -> None:
        """Release resources; also called after a crash. Must not raise."""

    def beat(self) -> None:
        """Say "still working" from inside a long step (between the stages of an analysis);
        in the part's own thread, once it is asked to stop, end the step (:class:`PartStopped`)."""
        self.heartbeat = self.clock()
        if self._stop.is_set() and threading.current_thread() is self._thread:
            raise PartStopped

    # lifecycle
    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def failed(self) -> bool:
        return self._failed

    def cpu_seconds(self) -> float | None:
        """The CPU time the part's thread has used (see :func:`thread_cpu_seconds`)."""
        thread = self._thread
        return thread_cpu_seconds(thread.native_id) if thread is not None else None

    def start(self) -> None:
        self._stop.clear()
        self._failed = False
        self.generation += 1
        self.heartbeat = self.started = self.clock()
        self._thread = threading.Thread(target=self._run, args=(self.generation,),
                                        name=self.name, daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        self._thread = None

    def pause(self) -> None:
        """Stop, and stay stopped until :meth:`resume`, failed or not (the gallery's hours)."""
        self.paused = True
        self.stop()

    def resume(self) -> None:
        self.paused = False
        self.start()

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def _run(self, generation: int) -> None:
        try:
            self.setup()
            while not self._stop.is_set() and generation == self.generation:
                busy = self.step()
                self.heartbeat = self.clock()
                if not busy:
                    self._stop.wait(self.idle_sleep)
        except PartStopped:  # asked to stop in the middle of a long step: stopped
            pass
        except OSError as exc:  # a device missing, lost or stalled: expected, no traceback
            self._failed = True
            self.last_error = f"{type(exc).__name__}: {exc}"
            log.warning("%s stopped: %s", self.name, exc, extra={"part": self.name})
        except Exception as exc:  # a bug: a part must never take the installation down
            self._failed = True
            self.last_error = f"{type(exc).__name__}: {exc}"
            log.exception("%s crashed", self.name, extra={"part": self.name})
        finally:
            if generation == self.generation:  # a stalled thread that wakes up after its
                try:                           # replacement started must not release the
                    self.teardown()            # replacement's resources (abandoned instead)
                except Exception:
                    log.exception("%s teardown failed", self.name, extra={"part": self.name})


class Supervisor:
    """Restarts parts that crashed or stalled; call :meth:`check` periodically."""

    def __init__(self, parts: list[Part], stall_after: float = 15.0, backoff_max: float = 30.0,
                 clock: Callable[[], float] = time.monotonic,
                 on_restart: Callable[[Part, str], None] | None = None,
                 busy_limit: float | None = None):
        self.parts = parts
        self.stall_after = stall_after
        self.busy_limit = BUSY_LIMIT_FACTOR * stall_after if busy_limit is None else busy_limit
        self.backoff_max = backoff_max
        self.clock = clock
        self.on_restart = on_restart
        self._due: dict[str, float] = {}
        self._backoff: dict[str, float] = {}
        # part -> (its generation, CPU seconds, checked when, last seen computing when)
        self._cpu: dict[str, tuple[int, float, float, float]] = {}
        self._slow: set[str] = set()  # parts said to be slow, not stuck, since their last beat

    def start(self) -> None:
        """Start every part but those paused on purpose (a gallery that opens closed)."""
        for p in self.parts:
            if not p.paused:
                p.start()

    def check(self) -> None:
        now = self.clock()
        for p in self.parts:
            if p.paused:  # stopped on purpose (gallery closed): no restart, none pending
                self._due.pop(p.name, None)
                self._backoff.pop(p.name, None)
                continue
            reason = None
            if p.failed or (p._thread is not None and not p.alive):
                reason = p.last_error or "thread ended"
            else:
                reason = self._stuck(p, now)
            if reason is None:
                if now - p.heartbeat < 1.0:
                    self._backoff.pop(p.name, None)
                continue
            due = self._due.get(p.name)
            if due is None:
                delay = min(self._backoff.get(p.name, 0.5) * 2, self.backoff_max)
                self._backoff[p.name] = delay
                self._due[p.name] = now + delay
                log.warning("%s failed (%s); restarting in %.1f s", p.name, reason, delay,
                            extra={"part": p.name})
                continue
            if now >= due:
                del self._due[p.name]
                p.restarts += 1
                p.stop(timeout=0.5)
                p.start()
                if self.on_restart:
                    self.on_restart(p, reason)

    def _stuck(self, p: Part, now: float) -> str | None:
        """Why ``p`` is stuck, or None: it beat within ``stall_after``, or its thread used the
        CPU since the check before and it beat within ``busy_limit`` (slow, not stuck: said
        once, not restarted)."""
        silent = now - p.heartbeat
        working = self._working(p, now)
        if silent <= self.stall_after:
            self._slow.discard(p.name)
            return None
        if now - working <= self.stall_after and silent <= self.busy_limit:
            if p.name not in self._slow:
                self._slow.add(p.name)
                log.info("%s: no heartbeat for %.1f s, but its thread is computing: slow, not "
                         "stuck (not restarted)", p.name, silent, extra={"part": p.name})
            return None
        if now - working <= self.stall_after:
            return f"no heartbeat for {silent:.1f} s, computing all along (a step that never ends)"
        return f"no heartbeat for {silent:.1f} s"

    def _working(self, p: Part, now: float) -> float:
        """When ``p``'s thread was last seen computing: using at least :data:`MIN_CPU_SHARE` of
        a core between two checks (a thread blocked in a read that wakes now and then uses
        next to nothing); its last beat where nothing says more."""
        cpu = p.cpu_seconds()
        seen = self._cpu.get(p.name)
        if cpu is None:
            self._cpu.pop(p.name, None)
            return p.heartbeat
        if seen is None or seen[0] != p.generation or cpu < seen[1]:
            seen = (p.generation, 0.0, p.started, p.started)  # a new thread: from its start
            if cpu > MIN_CPU_SHARE * (now - p.started):
                seen = (p.generation, cpu, now, now)
        elif cpu - seen[1] > MIN_CPU_SHARE * (now - seen[2]):
            seen = (p.generation, cpu, now, now)
        else:
            seen = (p.generation, cpu, now, seen[3])
        self._cpu[p.name] = seen
        return seen[3]

    def stop(self) -> None:
        """Ask every part to stop at once (a long step ends at its next beat), then join each:
        parts stop together, not one after another's timeout."""
        for p in self.parts:
            p._stop.set()
        for p in self.parts:
            p.stop()
