"""OAK cameras through depthai v3, and the same consumer on a host-only replay pipeline.

Both sources read BGR888i ``ImgFrame`` messages from a small output queue with
:func:`take_image`; a closed queue (``MessageQueue.QueueException``) means the pipeline is gone.
On a device that is an unplug or X_LINK error and :class:`capture.live.LiveFeed` reconnects; on
``depthai-replay:PATH`` (``dai.Pipeline(False)`` + ``ReplayVideo``, no device) it is the end of the
file. depthai searches for 11 s by default when no device is there; we set
``DEPTHAI_SEARCH_TIMEOUT`` (milliseconds) short unless the user set it.

Known depthai behaviour: when a non-looping ``ReplayVideo`` reaches the end it stops the pipeline
and the queue is closed with its last (at most ``maxSize``) frames still inside; they are lost.
"""
from __future__ import annotations

import datetime
import os
import time
from collections.abc import Callable

import cv2
import depthai as dai
import numpy as np

from capture.errors import EndOfStream, SourceNotFound, SourceStalled
from capture.live import LiveFeed
from capture.source import Source, SourceProperties


def take_image(queue, timeout: float) -> np.ndarray | None:
    """One BGR image from ``queue`` within ``timeout`` s, or None; ConnectionResetError if closed."""
    try:
        message = queue.get(datetime.timedelta(seconds=max(timeout, 0.0)))
    except dai.MessageQueue.QueueException as exc:
        raise ConnectionResetError(f"depthai queue closed ({exc})") from exc
    if message is None:
        return None
    return message.getCvFrame()


_USER_SEARCH_TIMEOUT = "DEPTHAI_SEARCH_TIMEOUT" in os.environ


def short_search(seconds: float) -> None:
    """Limit depthai's device search unless the user chose a limit in the environment."""
    if not _USER_SEARCH_TIMEOUT:
        os.environ["DEPTHAI_SEARCH_TIMEOUT"] = str(int(seconds * 1000))


def list_oak_devices(search_seconds: float = 0.5) -> list[tuple[str, str, str]]:
    """(device id, name, state) of every OAK visible over USB or the network."""
    short_search(search_seconds)
    return [(info.getDeviceId(), info.name, str(info.state).split(".")[-1])
            for info in dai.Device.getAllAvailableDevices()]


class _PipelineConnection:
    def __init__(self, device, pipeline, queue):
        self.device, self.pipeline, self.queue = device, pipeline, queue

    def read(self):
        return take_image(self.queue, 0.5)

    def close(self) -> None:
        self.pipeline.stop()
        if self.device is not None:
            self.device.close()


class DepthaiSource(Source):
    """A colour camera of an OAK device; ``device_id`` is a device id, a name or IP, or None."""

    def __init__(self, device_id: str | None = None, *, width: int = 1280, height: int = 720,
                 fps: float = 30.0, socket: str = "CAM_A", search_timeout: float = 2.0,
                 stall_timeout: float = 3.0, backoff_initial: float = 0.5,
                 backoff_max: float = 10.0, clock: Callable[[], float] = time.monotonic):
        super().__init__(clock=clock)
        self.spec = f"depthai:{device_id}" if device_id else "depthai"
        self._device_id = device_id
        self._request = (int(width), int(height), float(fps))
        self._socket = getattr(dai.CameraBoardSocket, socket)
        self._search_timeout = search_timeout
        self._feed_options = dict(stall_timeout=stall_timeout, backoff_initial=backoff_initial,
                                  backoff_max=backoff_max, clock=clock)
        self._feed: LiveFeed | None = None

    @classmethod
    def from_spec(cls, argument: str, **options) -> "DepthaiSource":
        return cls(argument or None, **options)

    def _connect(self) -> tuple[_PipelineConnection, str]:
        short_search(self._search_timeout)
        device = dai.Device(self._device_id) if self._device_id else dai.Device()
        try:
            pipeline = dai.Pipeline(device)
            width, height, fps = self._request
            camera = pipeline.create(dai.node.Camera).build(self._socket)
            output = camera.requestOutput((width, height), dai.ImgFrame.Type.BGR888i, fps=fps)
            queue = output.createOutputQueue(maxSize=2, blocking=False)
            pipeline.start()
        except Exception:
            device.close()
            raise
        return _PipelineConnection(device, pipeline, queue), device.getDeviceId()

    def _open(self) -> SourceProperties:
        try:
            connection, device_id = self._connect()
        except RuntimeError as exc:
            wanted = f"OAK device {self._device_id!r}" if self._device_id else "an OAK device"
            raise SourceNotFound(f"depthai: cannot find {wanted} within "
                                 f"{self._search_timeout:g} s ({exc}); is it plugged in? "
                                 f"`installation devices` lists what is visible") from exc
        width, height, fps = self._request
        self._feed = LiveFeed(lambda: self._connect()[0], (height, width, 3),
                              name=f"OAK {device_id}", **self._feed_options)
        self._feed.start(connection)
        return SourceProperties(width, height, fps, "BGR888i", f"OAK {device_id}")

    def _next(self, deadline: float):
        return self._feed.take(deadline)

    def _close(self) -> None:
        self._feed.stop()
        self._feed = None


class DepthaiReplaySource(Source):
    """A video file played by depthai's own ``ReplayVideo`` node on the host, no device needed.

    ``pace=True`` plays at the file's rate into a non-blocking queue, as a camera would;
    ``pace=False`` plays as fast as the consumer reads, through a blocking queue (no drops).
    """

    def __init__(self, path: str, *, pace: bool = True, loop: bool = False,
                 clock: Callable[[], float] = time.monotonic):
        super().__init__(clock=clock)
        self.spec = f"depthai-replay:{path}"
        self._path, self._pace, self._loop = path, pace, loop
        self._pipeline = None
        self._queue = None

    @classmethod
    def from_spec(cls, argument: str, **options) -> "DepthaiReplaySource":
        return cls(argument, **options)

    def _open(self) -> SourceProperties:
        if not os.path.isfile(self._path):
            raise SourceNotFound(f"depthai-replay: {self._path}: no such file")
        cap = cv2.VideoCapture(self._path)
        width, height = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        cap.release()
        if width <= 0 or height <= 0:
            raise SourceNotFound(f"depthai-replay: {self._path}: not a readable video")
        pipeline = dai.Pipeline(False)
        replay = pipeline.create(dai.node.ReplayVideo)
        replay.setReplayVideoFile(self._path)
        replay.setOutFrameType(dai.ImgFrame.Type.BGR888i)
        replay.setLoop(self._loop)
        fps = fps if fps > 0 else 30.0
        replay.setFps(fps if self._pace else 10_000.0)  # ReplayVideo's own default is not the file's
        self._queue = replay.out.createOutputQueue(maxSize=2, blocking=not self._pace)
        pipeline.start()
        self._pipeline = pipeline
        return SourceProperties(width, height, fps, "BGR888i",
                                f"depthai ReplayVideo {self._path}")

    def _next(self, deadline: float):
        while True:
            try:
                image = take_image(self._queue, min(deadline - self._clock(), 0.1))
            except ConnectionResetError:
                raise EndOfStream(f"{self._path}: end of replay") from None
            if image is not None:
                return image, self._clock()
            if self._clock() >= deadline:
                raise SourceStalled(f"depthai-replay {self._path}: no frame before the deadline")

    def _close(self) -> None:
        self._pipeline.stop()
        self._pipeline = self._queue = None
