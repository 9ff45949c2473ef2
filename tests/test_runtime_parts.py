"""The supervisor: crashed and stalled parts come back with backoff; a paused part stays down."""
from __future__ import annotations

import threading

import helpers
from fake_clock import FakeClock
from installation.runtime.parts.supervisor import Part, Supervisor


def wait_for(condition):
    """The helpers' wait, polled often: these parts are fast fakes."""
    helpers.wait_for(condition, seconds=30, every=0.005)


class Camera(Part):
    """Opens a numbered 'device' in setup; ``fail`` makes setup raise as a missing camera."""
    name = "camera"

    def __init__(self, clock):
        super().__init__(clock)
        self.fail = False
        self.opened, self.closed = [], []
        self.device = None

    def setup(self):
        if self.fail:
            raise FileNotFoundError("no camera at /dev/video0")
        self.device = len(self.opened)
        self.opened.append(self.device)

    def step(self):
        return False

    def teardown(self):
        if self.device is not None:
            self.closed.append(self.device)
            self.device = None


def failing_camera(backoff_max: float) -> tuple[FakeClock, Camera, Supervisor]:
    """(clock, camera, supervisor): a camera with no device, started under a supervisor on a
    test clock, returned once its first set-up has failed and its thread ended."""
    clock = FakeClock(0.0)
    cam = Camera(clock)
    cam.fail = True
    sup = Supervisor([cam], stall_after=5, backoff_max=backoff_max, clock=clock)
    sup.start()
    wait_for(lambda: cam.failed and not cam.alive)
    return clock, cam, sup


def test_a_part_failing_with_a_clip_error_is_one_line_and_restarts(caplog):
    """A replayed camera clip that cannot be read (an empty file) is a ClipError, written for
    people: it was logged as a crash with its traceback at every restart."""
    from capture.clip_file import ClipError
    clock = FakeClock(0.0)
    cam = Camera(clock)

    def broken():
        raise ClipError("replay: empty.avi: not a video OpenCV can read")

    cam.setup = broken
    sup = Supervisor([cam], stall_after=5, backoff_max=4, clock=clock)
    sup.start()
    wait_for(lambda: cam.failed and not cam.alive)
    assert "camera stopped: replay: empty.avi: not a video OpenCV can read" in caplog.text
    assert "crashed" not in caplog.text and "Traceback" not in caplog.text
    sup.check()  # schedules the restart
    clock.now = sup._due["camera"]
    sup.check()
    assert cam.restarts == 1
    sup.stop()


def test_a_crashed_part_restarts_after_a_growing_delay():
    clock, cam, sup = failing_camera(backoff_max=4)
    delays = []
    for _ in range(4):
        sup.check()  # schedules the restart
        due = sup._due["camera"]
        delays.append(due - clock.now)
        clock.now = due
        sup.check()  # restarts it (and it fails again)
        wait_for(lambda: cam.failed and not cam.alive)
    assert delays == [1.0, 2.0, 4.0, 4.0] and cam.restarts == 4
    cam.fail = False
    sup.check()
    clock.now = sup._due["camera"]
    sup.check()
    wait_for(lambda: cam.opened == [0])
    assert cam.alive and not cam.failed
    sup.stop()
    assert cam.closed == [0]


def test_a_failed_part_stays_down_while_paused():
    clock, cam, sup = failing_camera(backoff_max=1)
    sup.check()  # a restart is pending when the gallery closes
    cam.pause()
    cam.fail = False  # the camera is plugged back in during the night
    for _ in range(20):
        clock.now += 1.0
        sup.check()
    assert not cam.alive and cam.opened == [] and cam.restarts == 0
    cam.resume()  # morning
    wait_for(lambda: cam.opened == [0])
    sup.stop()


def test_a_stalled_part_is_replaced_and_its_old_thread_leaves_the_new_device_alone(monkeypatch):
    from installation.runtime.parts import supervisor
    monkeypatch.setattr(supervisor, "pool_activity", lambda: 0.0)  # no native pool works meanwhile
    clock = FakeClock(0.0)
    release = threading.Event()

    class Hanging(Camera):
        def step(self):
            if self.device == 0:
                release.wait()  # a read that hangs, as V4L2 does on unplug
            return False

    cam = Hanging(clock)
    sup = Supervisor([cam], stall_after=5, backoff_max=1, clock=clock)
    sup.start()
    wait_for(lambda: cam.opened == [0])
    hung = cam._thread
    clock.now = 6.0
    sup.check()  # no heartbeat for 6 s: restart scheduled
    clock.now = sup._due["camera"]
    sup.check()
    wait_for(lambda: cam.opened == [0, 1])
    release.set()  # the old thread wakes up after its replacement started
    hung.join(30)  # and leaves
    assert not hung.is_alive()
    assert cam.device == 1 and cam.closed == []  # the new device is still open
    assert cam.restarts == 1
    sup.stop()
    assert cam.closed == [1]


def test_a_long_step_ends_at_its_next_beat_when_the_part_is_stopped(caplog):
    """A part inside a long step (an analysis that beats between stages) stops at its next
    beat: the supervisor's stop joins it, with no crash logged and its teardown run."""
    import threading

    from installation.runtime.parts.supervisor import Part, Supervisor

    started, torn = threading.Event(), threading.Event()

    class Long(Part):
        name = "long"

        def step(self):
            started.set()
            while True:  # only a beat can end this step
                self.beat()
                threading.Event().wait(0.001)

        def teardown(self):
            torn.set()

    part = Long()
    sup = Supervisor([part])
    sup.start()
    assert started.wait(30)
    sup.stop()
    assert not part.alive and torn.is_set() and not part.failed
    assert "crashed" not in caplog.text


def test_a_part_computing_without_a_beat_is_slow_not_stuck_until_the_busy_limit(caplog):
    """A long native stage (a HiGHS solve on a busy PC) beats neither before it ends: its
    thread using the CPU is what tells it from a hung one, up to ``busy_limit``."""
    import numpy as np

    caplog.set_level("INFO", "installation")
    clock = FakeClock(0.0)
    release = threading.Event()

    class Computing(Part):
        name = "analysis"

        def step(self):
            x = np.random.default_rng(0).random((48, 48))
            while not release.is_set():
                np.linalg.svd(x)
            return False

    part = Computing(clock)
    sup = Supervisor([part], stall_after=1, backoff_max=1, clock=clock, busy_limit=4)
    sup.start()
    try:
        wait_for(lambda: (part.activity() or (0, 0))[0] > 0.02)
        sup.check()  # what the thread has used so far
        for _ in range(3):  # 1.2, 2.4, 3.6 s without a beat, computing all along
            used = part.activity()[0]
            wait_for(lambda used=used: part.activity()[0] > used + 0.05)  # > 2 % of 1.2 s
            clock.now += 1.2
            sup.check()
            assert sup._due == {} and part.restarts == 0
        assert caplog.text.count("slow, not stuck") == 1  # said once, not every check
        used = part.activity()[0]
        wait_for(lambda: part.activity()[0] > used + 0.05)
        clock.now += 1.2  # 4.8 s: past busy_limit, a step that never ends
        sup.check()
        assert "active all along" in caplog.text and "analysis" in sup._due
        clock.now = sup._due["analysis"]
        sup.check()
        assert part.restarts == 1
    finally:
        release.set()
        sup.stop()
