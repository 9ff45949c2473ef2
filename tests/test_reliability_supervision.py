"""Green under load (issue 25): the supervisor restarts only a part that is stuck.

Three parts under one supervisor on an injected clock, as a gallery has them side by side: one
that beats after every step (the camera), one computing for many heartbeats without a beat (an
analysis inside a long native stage on a busy PC), and one whose step hangs in a wait that
never ends (a read from an unplugged device). Only the hung one may be restarted; the slow one
is said once to be slow and left working, the beating one is never touched."""
from __future__ import annotations

import threading

import helpers
from fake_clock import FakeClock
from installation.runtime.parts import supervisor
from installation.runtime.parts.supervisor import MIN_SHARE, Part, Supervisor

STALL = 1.0  # stall_after, seconds on the injected clock
BUSY = 8.0  # busy_limit: past this the slow part would be stuck too; the test stays under it
STEP = 1.2  # the clock's advance between two checks


class Beating(Part):
    """Beats after each short step, as the camera does after each frame."""
    name = "camera"

    def step(self) -> bool:
        return False


class Computing(Part):
    """Computes in Python without a beat until released: slow, not stuck."""
    name = "analysis"

    def __init__(self, clock, release: threading.Event):
        super().__init__(clock)
        self.release = release

    def step(self) -> bool:
        total = 0
        while not self.release.is_set():
            total = (total + sum(range(2000))) % 7919
        return False


class Hanging(Part):
    """Its first thread's step waits for ever; a restarted one steps as usual."""
    name = "osc"

    def __init__(self, clock, release: threading.Event):
        super().__init__(clock)
        self.release = release

    def step(self) -> bool:
        if self.generation == 1:
            self.release.wait()
        return False


def cpu(part: Part) -> float:
    return (part.activity() or (0.0, 0))[0]


def test_only_the_stuck_part_is_restarted(monkeypatch, caplog):
    # no native pool works in this test: a pool at work would count for every part, and the
    # hung part would be found only at busy_limit (that judgement has its own test)
    monkeypatch.setattr(supervisor, "pool_activity", lambda: 0.0)
    caplog.set_level("INFO", "installation")
    clock = FakeClock(0.0)
    release = threading.Event()
    beating, computing, hanging = Beating(clock), Computing(clock, release), Hanging(clock,
                                                                                     release)
    sup = Supervisor([beating, computing, hanging], stall_after=STALL, backoff_max=1,
                     clock=clock, busy_limit=BUSY)
    sup.start()
    try:
        helpers.wait_for(lambda: cpu(computing) > 0.02, seconds=60, every=0.005)
        sup.check()  # what each thread has used so far
        restarted_at = None
        for k in range(5):  # 6 s on the clock without a beat from the computing part
            used = cpu(computing)
            # the computing part's thread uses more than the 2 % of a core the check asks
            helpers.wait_for(lambda used=used: cpu(computing) > used + 3 * MIN_SHARE * STEP,
                             seconds=60, every=0.005)
            clock.now += STEP
            # the beating part beats on the new time, as it would have over those 1.2 s
            helpers.wait_for(lambda: beating.heartbeat == clock.now, seconds=60, every=0.005)
            sup.check()
            assert computing.restarts == 0 and "analysis" not in sup._due
            assert beating.restarts == 0 and "camera" not in sup._due
            if hanging.restarts and restarted_at is None:
                restarted_at = k
        assert restarted_at is not None, "the hung part was never restarted"
        assert hanging.restarts == 1 and hanging.generation == 2
        helpers.wait_for(lambda: hanging.heartbeat == clock.now, seconds=60, every=0.005)
        assert caplog.text.count("analysis: no heartbeat") == 1  # said once: slow, not stuck
        assert "slow, not stuck" in caplog.text
        assert "osc failed (no heartbeat for" in caplog.text
        assert "analysis failed" not in caplog.text and "camera failed" not in caplog.text
    finally:
        release.set()
        sup.stop()
