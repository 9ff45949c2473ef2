"""USB cameras through OpenCV's V4L2 backend.

We ask for MJPG at the requested size and rate (uncompressed YUYV cannot carry 720p30 over USB 2)
and a one-frame driver buffer, and keep only the newest frame (:mod:`capture.feed`), so latency
never grows. ``capture_factory`` is the lowest level: tests replace ``cv2.VideoCapture`` with an
object that stalls, fails, vanishes and comes back.
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2

from capture.clip_file import fourcc_text
from capture.errors import DeviceUnavailable, SourceNotFound
from capture.feed import LiveFeed
from capture.source import Source, SourceProperties

SYSFS = "/sys/class/video4linux"


@dataclass(frozen=True)
class V4L2Device:
    path: str  # /dev/videoN
    name: str  # the driver's name for the camera, e.g. "HD Pro Webcam C920"
    index: int  # 0 for the node that captures; metadata nodes of the same camera have 1, 2...


def list_v4l2_devices(sysfs: str = SYSFS) -> list[V4L2Device]:
    """Every video4linux node, from sysfs (instant; opens no device)."""
    try:
        entries = sorted(os.listdir(sysfs), key=lambda e: (len(e), e))
    except FileNotFoundError:
        return []
    devices = []
    for entry in entries:
        name = _read_text(os.path.join(sysfs, entry, "name")) or entry
        index = _read_text(os.path.join(sysfs, entry, "index"))
        devices.append(V4L2Device(f"/dev/{entry}", name, int(index) if index.isdigit() else 0))
    return devices


def resolve_device(target: str, sysfs: str = SYSFS) -> str:
    """``/dev/videoN``, ``N`` or a camera name (case-insensitive) to a device path."""
    if target.startswith("/"):
        return target
    if target.isdigit():
        return f"/dev/video{target}"
    devices = list_v4l2_devices(sysfs)
    matches = [d for d in devices if d.name.lower() == target.lower()]
    if not matches:
        known = ", ".join(f"{d.path} ({d.name})" for d in devices) or "none"
        raise SourceNotFound(f"v4l2: no camera named {target!r}; cameras here: {known}")
    return min(matches, key=lambda d: (d.index, d.path)).path


def _read_text(path: str) -> str:
    try:
        with open(path) as f:
            return f.read().strip()
    except OSError:
        return ""


class _CaptureConnection:
    def __init__(self, cap):
        self.cap = cap

    def read(self):
        ok, image = self.cap.read()
        return image if ok else None

    def close(self) -> None:
        self.cap.release()


class V4L2Source(Source):
    """A V4L2 camera that reconnects by itself; see :class:`capture.feed.LiveFeed`."""

    def __init__(self, device: str = "0", *, width: int = 1280, height: int = 720,
                 fps: float = 30.0, fourcc: str = "MJPG", stall_timeout: float = 2.0,
                 max_failures: int = 5, backoff_initial: float = 0.1, backoff_max: float = 5.0,
                 capture_factory: Callable = cv2.VideoCapture, sysfs: str = SYSFS,
                 clock: Callable[[], float] = time.monotonic):
        super().__init__(clock=clock)
        self.spec = f"v4l2:{device}"
        self._target, self._sysfs = device, sysfs
        self._request = (int(width), int(height), float(fps), fourcc)
        self._factory = capture_factory
        self._feed_options = dict(stall_timeout=stall_timeout, max_failures=max_failures,
                                  backoff_initial=backoff_initial, backoff_max=backoff_max,
                                  clock=clock)
        self._path = ""
        self._feed: LiveFeed | None = None

    @classmethod
    def from_spec(cls, argument: str, **options) -> "V4L2Source":
        return cls(argument or "0", **options)

    @classmethod
    def problem(cls, argument: str) -> str | None:
        try:
            path = resolve_device(argument or "0")
        except SourceNotFound as exc:
            return f"{exc}; see `installation devices`"
        if not os.path.exists(path):
            return (f"{path} does not exist; plug the camera in, or pick one from "
                    "`installation devices`")
        return None

    @property
    def feed(self) -> LiveFeed | None:
        """Counters (reconnects, dropped) for monitoring."""
        return self._feed

    def _connect(self) -> tuple[_CaptureConnection, SourceProperties]:
        cap = self._factory(self._path, cv2.CAP_V4L2)
        if not cap.isOpened():
            cap.release()
            raise DeviceUnavailable(f"v4l2: {self._path} exists but does not open (busy in "
                                    f"another program, or not a capture node)")
        width, height, fps, fourcc = self._request
        cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*fourcc))
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        cap.set(cv2.CAP_PROP_FPS, fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        props = SourceProperties(
            width=int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            height=int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
            fps=float(cap.get(cv2.CAP_PROP_FPS)) or fps,
            pixel_format=fourcc_text(cap.get(cv2.CAP_PROP_FOURCC)),
            device=f"{self._path} ({self._device_name()})")
        return _CaptureConnection(cap), props

    def _device_name(self) -> str:
        entry = os.path.basename(self._path)
        return _read_text(os.path.join(self._sysfs, entry, "name")) or entry

    def _open(self) -> SourceProperties:
        self._path = resolve_device(self._target, self._sysfs)
        if not os.path.exists(self._path):
            known = ", ".join(d.path for d in list_v4l2_devices(self._sysfs)) or "none"
            raise SourceNotFound(f"v4l2: {self._path} does not exist (is the camera plugged "
                                 f"in?); video devices here: {known}")
        connection, props = self._connect()
        self._feed = LiveFeed(lambda: self._connect()[0], (props.height, props.width, 3),
                              name=f"v4l2 {self._path}", **self._feed_options)
        self._feed.start(connection)
        return props

    def _next(self, deadline: float):
        return self._feed.take(deadline)

    def _close(self) -> None:
        self._feed.stop()
        self._feed = None
