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
never finish. So a part that has not beaten for ``stall_after`` is stuck only if its thread
has not been active either over that time: not run on a CPU nor waited for one, and not woken
again and again as a thread waiting for the interpreter's lock is (the kernel's
``/proc/self/task/TID/schedstat`` stands still for a read that hangs or a lock never
released). A thread inside a native call that hands its work to a library's pool (OpenBLAS,
OpenCV, HiGHS) waits for it unseen, so the pools' threads (the process's threads that are not
Python's) being active counts for any part too; a part truly stuck while the pools work
elsewhere is then found at ``busy_limit``, where a part active without a beat (a step that
never ends) is stuck all the same. Where the kernel does not say (not Linux), the heartbeat
alone judges, as before.
"""
from __future__ import annotations

import logging
import os
import threading
import time
from typing import Callable

from capture.errors import CaptureError
from installation.errors import InstallationError

log = logging.getLogger(__name__)
# what a part may fail with that is not a bug: a device missing, lost or stalled, and the two
# packages' errors written for people (a replayed clip that is corrupt or cannot loop), each
# one line in the log; anything else is a bug and keeps its traceback
EXPECTED = (OSError, CaptureError, InstallationError)
# how long the gallery's shutdown waits for the parts' threads, all together: the aim is
# for the process gone within 3 s of its deadline on a loaded two-core PC, where the loop's last
# tick took up to 2 s at a load of 15 to 20 and the main thread, starved of the interpreter by
# the parts still running, came back from this wait up to 0.3 s late (more at times). A part not
# ended by then is left behind (a daemon; the process leaves past it with os._exit): an analysis
# in a long stage, or a recording whose finish waits on a loaded disk, which every frame it
# appended survives (the next start recovers it, see capture.partial)
STOP_SECONDS = 1.0
BUSY_LIMIT_FACTOR = 12  # a part active with no beat for this many stall_after is stuck
MIN_SHARE = 0.02  # of a core, run or waited for, between two checks: less is not computing
MIN_WAKEUPS = 20.0  # a second: a thread put on a CPU less often is not contending for the GIL


def pool_activity() -> float | None:
    """The seconds the process's threads that are not Python's (native libraries' pools) have
    run on a CPU or waited for one, or None where the kernel does not say."""
    python = {t.native_id for t in threading.enumerate()}
    try:
        tasks = [int(t) for t in os.listdir("/proc/self/task")]
    except (OSError, ValueError):
        return None
    return sum(a[0] for t in tasks if t not in python and (a := thread_activity(t)) is not None)


def thread_activity(native_id: int | None) -> tuple[float, int] | None:
    """(seconds a thread of this process has run on a CPU or waited in the run queue for one,
    the times it was put on a CPU), or None where the kernel does not say (not Linux, the
    thread gone). A thread starved of the interpreter's lock wakes every 5 ms to ask for it:
    it barely runs, but is put on a CPU 200 times a second."""
    if native_id is None:
        return None
    try:
        with open(f"/proc/self/task/{native_id}/schedstat", "rb") as f:
            run, wait, slices = (int(v) for v in f.read().split()[:3])
    except (OSError, ValueError):
        return None
    return (run + wait) / 1e9, slices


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
        self._stop_asked: float | None = None  # when stop was asked, for the shutdown's log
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

    def activity(self) -> tuple[float, int] | None:
        """How active the part's thread has been (see :func:`thread_activity`)."""
        thread = self._thread
        return thread_activity(thread.native_id) if thread is not None else None

    def start(self) -> None:
        self._stop.clear()
        self._stop_asked = None
        self._failed = False
        self.generation += 1
        self.heartbeat = self.started = self.clock()
        self._thread = threading.Thread(target=self._run, args=(self.generation,),
                                        name=self.name, daemon=True)
        self._thread.start()

    def ask_stop(self) -> None:
        """Ask the part's thread to stop (it ends at its next beat or step) without waiting."""
        if not self._stop.is_set():
            self._stop_asked = self.clock()
        self._stop.set()

    def stop(self, timeout: float = 5.0) -> bool:
        """Ask, and wait up to ``timeout`` for the thread to end; False when it has not (a
        step still running: the thread is a daemon, left behind, and says so)."""
        self.ask_stop()
        thread = self._thread  # kept while joined: its beat() knows itself by it
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout)
        self._thread = None
        if thread is not None and thread.is_alive() and thread is not threading.current_thread():
            log.warning("%s did not stop within %.1f s of being asked; left behind", self.name,
                        timeout, extra={"part": self.name})
            return False
        return True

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
        except EXPECTED as exc:
            self._failed = True
            self.last_error = f"{type(exc).__name__}: {exc}"
            log.warning("%s stopped: %s", self.name, exc, extra={"part": self.name})
        except Exception as exc:  # a bug: a part must never take the installation down
            self._failed = True
            self.last_error = f"{type(exc).__name__}: {exc}"
            log.exception("%s crashed", self.name, extra={"part": self.name})
        finally:
            if generation == self.generation:  # a stalled thread that wakes up after its
                began = self.clock()           # replacement started must not release the
                try:                           # replacement's resources (abandoned instead)
                    self.teardown()
                except Exception:
                    log.exception("%s teardown failed", self.name, extra={"part": self.name})
                self._log_stopped(began)

    def _log_stopped(self, teardown_began: float) -> None:
        """At DEBUG, how long the part took to stop once asked, and its teardown's share: where
        a slow shutdown's time went (``benchmarks/shutdown.py`` reads the ``stop`` extra)."""
        asked = self._stop_asked
        if asked is None:
            return  # not asked: the thread ended of itself (a crash, said above)
        now = self.clock()
        log.debug("%s stopped %.3f s after it was asked (teardown %.3f s)", self.name,
                  now - asked, now - teardown_began,
                  extra={"stop": f"part {self.name}", "seconds": round(now - asked, 4)})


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
        # part -> (its generation, activity, checked when, last seen active when)
        self._seen: dict[str, tuple[int, tuple[float, int], float, float]] = {}
        self._slow: set[str] = set()  # parts said to be slow, not stuck, since their last beat
        self._pools: tuple[float, float, float] | None = None  # activity, checked, active when

    def start(self) -> None:
        """Start every part but those paused on purpose (a gallery that opens closed)."""
        for p in self.parts:
            if not p.paused:
                p.start()

    def check(self) -> None:
        now = self.clock()
        self._check_pools(now)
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
        """Why ``p`` is stuck, or None: it beat within ``stall_after``, or its thread was
        active lately and it beat within ``busy_limit`` (slow, not stuck: said once, not
        restarted)."""
        silent = now - p.heartbeat
        working = self._working(p, now)
        if silent <= self.stall_after:
            self._slow.discard(p.name)
            return None
        if now - working <= self.stall_after and silent <= self.busy_limit:
            if p.name not in self._slow:
                self._slow.add(p.name)
                log.info("%s: no heartbeat for %.1f s, but its thread is active: slow, not "
                         "stuck (not restarted)", p.name, silent, extra={"part": p.name})
            return None
        if now - working <= self.stall_after:
            return f"no heartbeat for {silent:.1f} s, active all along (a step that never ends)"
        return f"no heartbeat for {silent:.1f} s"

    def _working(self, p: Part, now: float) -> float:
        """When ``p``'s thread was last seen active between two checks (run or waited for at
        least :data:`MIN_SHARE` of a core, or put on a CPU :data:`MIN_WAKEUPS` times a
        second: a thread blocked in a read that wakes now and then does neither); its last
        beat where nothing says more."""
        active = p.activity()
        seen = self._seen.get(p.name)
        if active is None:
            self._seen.pop(p.name, None)
            return p.heartbeat
        if seen is None or seen[0] != p.generation or active[1] < seen[1][1]:
            seen = (p.generation, (0.0, 0), p.started, p.started)  # a new thread: from its start
        grew = (active[0] - seen[1][0] > MIN_SHARE * (now - seen[2])
                or active[1] - seen[1][1] > MIN_WAKEUPS * (now - seen[2]))
        self._seen[p.name] = (p.generation, active, now, now if grew else seen[3])
        return max(self._seen[p.name][3], self._pools[2] if self._pools else -1e18)

    def _check_pools(self, now: float) -> None:
        """Note whether the native pools were active since the check before."""
        active = pool_activity()
        if active is None:
            self._pools = None
            return
        last = self._pools or (active, now, -1e18)
        grew = active - last[0] > MIN_SHARE * (now - last[1])
        self._pools = (active, now, now if grew else last[2])

    def stop(self, timeout: float = STOP_SECONDS) -> list[str]:
        """Ask every part to stop at once (a long step ends at its next beat), then join each
        in turn within one shared ``timeout``: parts stop together, and the whole takes at
        most ``timeout``, not one part's timeout after another's. Returns the names of the
        parts whose threads had not ended by then (left behind, each said in the log)."""
        for p in self.parts:
            p.ask_stop()
        deadline = self.clock() + timeout
        return [p.name for p in self.parts
                if not p.stop(timeout=max(0.0, deadline - self.clock()))]
