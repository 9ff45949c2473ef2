"""The V4L2 source with ``cv2.VideoCapture`` replaced, at the lowest level, by a scripted fake
camera that stalls, fails, returns nonsense, vanishes and comes back."""
from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from capture import DeviceLost, DeviceUnavailable, SourceNotFound, SourceStalled
from capture.v4l2 import V4L2Source, list_v4l2_devices, resolve_device
from helpers import wait_for

W, H = 64, 48


class Camera:
    """The physical camera the fakes talk to; tests flip its state while the source runs."""

    def __init__(self):
        self.plugged = True
        self.mode = "ok"  # ok | stall | fail | nonsense
        self.counter = 0
        self.opens = 0
        self.failed_reads = 0  # reads answered "no frame" (unplugged or failing)
        self.release = threading.Event()  # ends a stall
        self.requested = {}


class FakeCapture:
    """The cv2.VideoCapture surface V4L2Source uses: isOpened, set, get, read, release."""

    def __init__(self, camera: Camera, path, api):
        assert api == cv2.CAP_V4L2
        self.camera, self.path = camera, path
        self.opened = camera.plugged
        camera.opens += 1

    def isOpened(self):
        return self.opened

    def set(self, prop, value):
        self.camera.requested[prop] = value
        return True

    def get(self, prop):
        return {cv2.CAP_PROP_FRAME_WIDTH: W, cv2.CAP_PROP_FRAME_HEIGHT: H,
                cv2.CAP_PROP_FPS: 30.0,
                cv2.CAP_PROP_FOURCC: cv2.VideoWriter_fourcc(*"MJPG")}.get(prop, 0.0)

    def read(self):
        camera = self.camera
        time.sleep(0.005)  # the camera's frame period (200 fps): the stimulus, not a wait
        if not camera.plugged or camera.mode == "fail":
            camera.failed_reads += 1
            return False, None
        if camera.mode == "stall":
            camera.release.wait(5.0)  # like an unplugged UVC camera: read() just hangs
            return False, None
        if camera.mode == "nonsense":
            return True, np.zeros((3, 3), np.float32)
        camera.counter += 1
        return True, np.full((H, W, 3), camera.counter % 256, np.uint8)

    def release(self):
        self.opened = False


@pytest.fixture
def camera(tmp_path):
    return Camera()


def make_source(camera, tmp_path, **options):
    (tmp_path / "video7").mkdir()
    (tmp_path / "video7" / "name").write_text("Fake Cam\n")
    (tmp_path / "video7" / "index").write_text("0\n")
    (tmp_path / "dev").mkdir()
    device = tmp_path / "dev" / "video7"  # the source looks its name up by the node's basename
    device.touch()
    options = dict(width=W, height=H, stall_timeout=0.3, max_failures=3, backoff_initial=0.02,
                   backoff_max=0.1) | options
    return V4L2Source(str(device), capture_factory=lambda path, api: FakeCapture(camera, path, api),
                      sysfs=str(tmp_path), **options)


def read_until(source, predicate, seconds=5.0):
    """Read frames, ignoring stalls and losses, until ``predicate(frame)``; return all read."""
    frames, errors = [], []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            frame = source.read(timeout=0.1)
        except (TimeoutError, ConnectionResetError) as exc:
            errors.append(exc)
            continue
        frames.append(frame)
        if predicate(frame):
            return frames, errors
    raise AssertionError(f"condition not reached; errors {errors[-3:]}")


def assert_monotonic(frames):
    assert all(b.index > a.index and b.timestamp > a.timestamp for a, b in zip(frames, frames[1:]))


def test_negotiates_mjpg_one_buffer_and_reports_properties(camera, tmp_path):
    with make_source(camera, tmp_path, fps=30) as source:
        props = source.properties
        frame = source.read(timeout=1.0)
    assert (props.width, props.height, props.fps, props.pixel_format) == (W, H, 30.0, "MJPG")
    assert "Fake Cam" in props.device
    assert camera.requested[cv2.CAP_PROP_BUFFERSIZE] == 1
    assert camera.requested[cv2.CAP_PROP_FOURCC] == cv2.VideoWriter_fourcc(*"MJPG")
    assert frame.index == 0 and frame.image.shape == (H, W, 3)


def test_keeps_only_the_newest_frame(camera, tmp_path):
    with make_source(camera, tmp_path) as source:
        first = int(source.read(timeout=1.0).image[0, 0, 0])
        target = first + 30
        wait_for(lambda: camera.counter >= target)  # 30 frames delivered, none taken
        frame = source.read(timeout=1.0)
        # no backlog of old frames: what comes is at least the newest one that had arrived
        # (the camera counts a frame just before the feed stores it)
        assert int(frame.image[0, 0, 0]) >= target - 1
        assert source.feed.dropped >= 28


def test_stall_is_a_timeout_then_reconnects(camera, tmp_path):
    with make_source(camera, tmp_path) as source:
        before, _ = read_until(source, lambda f: True)
        opens = camera.opens
        camera.mode = "stall"
        with pytest.raises(SourceStalled):
            source.read(timeout=0.1)
            source.read(timeout=0.1)
        # past the stall timeout the supervisor abandons the hung read and opens the camera again
        wait_for(lambda: camera.opens > opens, seconds=10, every=0.005, what="a reopen")
        camera.mode = "ok"  # the new connection reads frames again (or stalls once more first)
        after, errors = read_until(source, lambda f: True)
        camera.release.set()
    assert source.feed is None  # closed
    assert_monotonic(before + after)


def test_unplug_is_a_lost_device_until_it_comes_back(camera, tmp_path):
    with make_source(camera, tmp_path) as source:
        before, _ = read_until(source, lambda f: f.index >= 5)
        opens = camera.opens
        camera.plugged = False
        # the failed reads make the supervisor give the connection up and try to reopen it
        wait_for(lambda: camera.opens > opens, seconds=10, every=0.005, what="a reopen")
        with pytest.raises(DeviceLost, match="reconnecting"):
            source.read(timeout=0.2)
        with pytest.raises(ConnectionResetError):  # the builtin callers catch
            source.read(timeout=0.1)
        opens = camera.opens
        camera.plugged = True
        after, _ = read_until(source, lambda f: f.index >= before[-1].index + 5)
        reconnects = source.feed.reconnects
    assert camera.opens > opens and reconnects >= 1
    assert_monotonic(before + after)


@pytest.mark.parametrize("mode", ["fail", "nonsense"])
def test_failures_and_nonsense_frames_cause_a_reconnect(camera, tmp_path, mode):
    with make_source(camera, tmp_path) as source:
        before, _ = read_until(source, lambda f: True)
        opens = camera.opens
        camera.mode = mode
        wait_for(lambda: camera.opens > opens, seconds=10, every=0.005, what="a reconnect")
        camera.mode = "ok"
        after, _ = read_until(source, lambda f: True)
        frames = before + after
    assert all(f.image.shape == (H, W, 3) and f.image.dtype == np.uint8 for f in frames)
    assert_monotonic(frames)


def test_timestamps_stay_monotonic_when_the_clock_steps_back(camera, tmp_path):
    now = [100.0]
    lock = threading.Lock()

    def clock():
        with lock:
            now[0] += 0.001
            return now[0]

    with make_source(camera, tmp_path, clock=clock) as source:
        first = source.read(timeout=1.0)
        with lock:
            now[0] -= 50.0  # e.g. a backend that restarts its clock on reconnect
        second = source.read(timeout=1.0)
    assert second.timestamp > first.timestamp and second.index == first.index + 1


def test_missing_and_unopenable_devices_fail_clearly(camera, tmp_path):
    with pytest.raises(SourceNotFound, match="plugged in"):
        V4L2Source(str(tmp_path / "nothing")).open()
    camera.plugged = False
    with pytest.raises(DeviceUnavailable, match="busy"):
        make_source(camera, tmp_path).open()


def test_device_names_from_sysfs(tmp_path):
    for entry, name, index in [("video0", "Fake Cam", 0), ("video1", "Fake Cam", 1),
                               ("video2", "Other", 0)]:
        (tmp_path / entry).mkdir()
        (tmp_path / entry / "name").write_text(name + "\n")
        (tmp_path / entry / "index").write_text(f"{index}\n")
    assert [d.path for d in list_v4l2_devices(str(tmp_path))] == [
        "/dev/video0", "/dev/video1", "/dev/video2"]
    assert resolve_device("fake cam", str(tmp_path)) == "/dev/video0"
    assert resolve_device("Other", str(tmp_path)) == "/dev/video2"
    assert resolve_device("3", str(tmp_path)) == "/dev/video3"
    with pytest.raises(SourceNotFound, match="Fake Cam"):
        resolve_device("Missing", str(tmp_path))
    assert list_v4l2_devices(str(tmp_path / "none")) == []
