"""Frame pacing on an absolute clock: frame k is due at t0 + k / fps.

Scheduling each frame from the previous one drifts (every sleep overshoots a little and the
errors add up); scheduling from t0 does not. When a frame comes too late for its slot, the slots
that passed are skipped and counted as dropped, and the schedule stays where it was.
"""
from __future__ import annotations

import time
from typing import Callable


class FramePacer:
    """Waits until each frame is due. ``clock`` and ``sleep`` are injectable for tests.

    ``lead`` wakes that many seconds before the due time: with vsync a swap waits for the next
    refresh, so waking half a refresh early lands each frame on the refresh nearest its time.
    """

    def __init__(self, fps: float, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep, lead: float = 0.0):
        if fps <= 0:
            raise ValueError(f"fps must be positive, not {fps}")
        self.fps = float(fps)
        self.lead = float(lead)
        self._clock = clock
        self._sleep = sleep
        self.t0: float | None = None
        self.frame = 0  # the slot the next frame goes into
        self.dropped = 0

    def due(self, frame: int) -> float:
        """When slot ``frame`` is due, on the clock (after the first :meth:`wait`)."""
        return self.t0 + frame / self.fps

    def until_due(self) -> float | None:
        """Seconds until the next frame's slot is due (0 when it is already; None before the
        first :meth:`wait`): when the picture being made now will be shown."""
        if self.t0 is None:
            return None
        return max(0.0, self.due(self.frame) - self.lead - self._clock())

    def wait(self) -> int:
        """Block until the next frame is due; returns how many slots were missed before it.

        The first call starts the clock. A frame is on time anywhere within its slot
        [due, due + 1/fps); later than that, it takes the current slot and the passed ones count
        as dropped.
        """
        now = self._clock()
        if self.t0 is None:
            self.t0 = now
        missed = max(0, int((now - self.due(self.frame)) * self.fps))
        self.frame += missed
        self.dropped += missed
        delay = self.due(self.frame) - self.lead - now
        if delay > 0:
            self._sleep(delay)
        self.frame += 1
        return missed
