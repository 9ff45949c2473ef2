"""How the gallery ends: SIGTERM (systemd's stop) and SIGINT (Ctrl-C) end it gently, and its
releases are timed.

On a signal the loop finishes the clip being written and its frame, then exits, instead of
dying with a half-written file. The run's releases (the parts' threads, the frame stores, GL,
the output, the servers) unwind from a :class:`ShutdownStack`, which logs at DEBUG how long
each took: a shutdown that overruns its deadline on a loaded machine says where its time went
(``benchmarks/shutdown.py`` prints these per release, from the ``stop`` extra). The unwinding
has one deadline, :data:`SHUTDOWN_SECONDS` from its start, shared by every release that waits
(the parts' joins) and by the status server's close after the gallery's stack: however late
one wait returns on a loaded machine, the ones after it get only what is left.
"""
from __future__ import annotations

import logging
import signal
import threading
import time
from contextlib import ExitStack

log = logging.getLogger(__name__)

# seconds from the loop's end for everything that waits in the shutdown (the parts' joins, the
# status server's close): the aim is an exit within 3 s of the gallery's deadline, and the rest
# is the loop's last tick, the logs' close and the process's end
SHUTDOWN_SECONDS = 2.0


def stop_on_signals(stop: threading.Event) -> None:
    """SIGTERM and SIGINT set ``stop``. Only the main thread may install handlers: a gallery
    run from another thread (the tests) leaves them as they are."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        log.info("signal %d: finishing the clip being written, then exiting", signum)
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def timed_stop(stage: str, began: float) -> None:
    """Log at DEBUG the seconds since ``began`` (``time.monotonic``) that ``stage`` took."""
    seconds = time.monotonic() - began
    log.debug("%s took %.3f s", stage, seconds,
              extra={"stop": stage, "seconds": round(seconds, 4)})


class _TimedRelease:
    """A context manager entered as itself, whose exit is timed as ``release NAME``."""

    def __init__(self, manager):
        self.manager = manager

    def __enter__(self):
        return type(self.manager).__enter__(self.manager)

    def __exit__(self, *exc):
        began = time.monotonic()
        try:
            return type(self.manager).__exit__(self.manager, *exc)
        finally:
            timed_stop(f"release {type(self.manager).__name__}", began)


class ShutdownStack(ExitStack):
    """An ExitStack whose every release (a context's exit, a callback) and whose whole unwinding
    are timed at DEBUG; otherwise exactly an ExitStack (the same order, the same exceptions).

    Its deadline is ``budget`` seconds on ``clock`` after the unwinding begins; :meth:`left`
    is what remains of it, for a release pushed with :meth:`bounded` and for whoever waits
    after the stack (the status server)."""

    def __init__(self, budget: float = SHUTDOWN_SECONDS, clock=time.monotonic):
        super().__init__()
        self.budget, self.clock = budget, clock
        self.deadline: float | None = None  # set when the unwinding begins

    def left(self) -> float:
        """Seconds to the deadline, never below 0 (the whole budget before the unwinding)."""
        if self.deadline is None:
            return self.budget
        return max(0.0, self.deadline - self.clock())

    def bounded(self, fn, cap: float):
        """Push ``fn(timeout=...)``, called at the unwinding with what is left of the deadline,
        at most ``cap``; timed under ``fn``'s own name."""
        def release():
            return fn(timeout=min(cap, self.left()))

        release.__qualname__ = getattr(fn, "__qualname__", type(fn).__name__)
        return self.callback(release)

    def enter_context(self, cm):
        return super().enter_context(_TimedRelease(cm))

    def callback(self, fn, /, *args, **kwds):
        name = f"release {getattr(fn, '__qualname__', type(fn).__name__)}"

        def timed(*a, **k):
            began = time.monotonic()
            try:
                return fn(*a, **k)
            finally:
                timed_stop(name, began)

        super().callback(timed, *args, **kwds)
        return fn

    def __exit__(self, *exc):
        began = time.monotonic()
        self.deadline = self.clock() + self.budget
        try:
            return super().__exit__(*exc)
        finally:
            timed_stop("release all", began)
