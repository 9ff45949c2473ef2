"""OAK cameras through depthai v3, and the same consumer on a host-only replay pipeline.

Both sources read BGR888i ``ImgFrame`` messages from a small output queue with
:func:`take_image`; a closed queue (``MessageQueue.QueueException``) means the pipeline is gone.
On a device that is an unplug or X_LINK error and :class:`capture.live.LiveFeed` reconnects; on
``depthai-replay:PATH`` (``dai.Pipeline(False)`` + ``ReplayVideo``, no device) it is the end of the
file. depthai searches for 11 s by default when no device is there; we set
``DEPTHAI_SEARCH_TIMEOUT`` (milliseconds) short unless the user set it.

``properties`` describe what arrives, not what was asked for: ``open()`` waits for the first
``ImgFrame`` and takes width and height from its image (a camera may not offer the requested
size). The OAK source keeps the requested fps unless the device timestamps of its first few frames
show a rate more than 5 % off; the replay source reports the file's rate, which it paces to.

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


def take_message(queue, timeout: float):
    """One ``ImgFrame`` from ``queue`` within ``timeout`` s, or None; ConnectionResetError if closed."""
    try:
        return queue.get(datetime.timedelta(seconds=max(timeout, 0.0)))
    except dai.MessageQueue.QueueException as exc:
        raise ConnectionResetError(f"depthai queue closed ({exc})") from exc


def take_image(queue, timeout: float) -> np.ndarray | None:
    """One BGR image from ``queue`` within ``timeout`` s, or None; ConnectionResetError if closed."""
    message = take_message(queue, timeout)
    return None if message is None else message.getCvFrame()


def first_frame(queue, timeout: float, clock: Callable[[], float]):
    """(first ``ImgFrame``, its BGR image, arrival on ``clock``), or None if none came in time."""
    deadline = clock() + timeout
    while True:
        message = take_message(queue, min(deadline - clock(), 0.1))
        if message is not None:
            return message, message.getCvFrame(), clock()
        if clock() >= deadline:
            return None


def frame_size(message, image: np.ndarray) -> tuple[int, int]:
    """(width, height) delivered: the decoded image's, which the consumer gets; else the header's."""
    if isinstance(image, np.ndarray) and image.ndim >= 2 and image.size:
        return int(image.shape[1]), int(image.shape[0])
    return int(message.getWidth()), int(message.getHeight())


def measured_fps(messages, requested: float, tolerance: float = 0.05) -> float:
    """``requested``, unless the device timestamps of ``messages`` show another rate.

    Sequence numbers count the frames a non-blocking queue dropped in between. The requested
    figure is kept when the measurement is within ``tolerance`` (it is the exact nominal rate).
    """
    if len(messages) < 2:
        return requested
    frames = messages[-1].getSequenceNum() - messages[0].getSequenceNum()
    seconds = (messages[-1].getTimestampDevice() - messages[0].getTimestampDevice()).total_seconds()
    if frames <= 0 or seconds <= 0:
        return requested
    fps = frames / seconds
    if requested > 0 and abs(fps - requested) <= tolerance * requested:
        return requested
    return round(fps, 2)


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
        try:
            width, height, fps = self._probe(connection, device_id)
        except BaseException:
            connection.close()
            raise
        self._feed = LiveFeed(lambda: self._connect()[0], (height, width, 3),
                              name=f"OAK {device_id}", **self._feed_options)
        self._feed.start(connection)
        return SourceProperties(width, height, fps, "BGR888i", f"OAK {device_id}")

    def _probe(self, connection: "_PipelineConnection", device_id: str,
               samples: int = 6) -> tuple[int, int, float]:
        """(width, height, fps) the device delivers, from its first few frames (they are lost)."""
        wanted_fps = self._request[2]
        timeout = self._feed_options["stall_timeout"]
        try:
            first = first_frame(connection.queue, timeout, self._clock)
        except ConnectionResetError as exc:
            raise SourceNotFound(f"OAK {device_id}: the camera closed before its first "
                                 f"frame ({exc})") from exc
        if first is None:
            raise SourceStalled(f"OAK {device_id}: opened, but no frame within {timeout:g} s")
        message, image, arrival = first
        width, height = frame_size(message, image)
        messages = [message]
        window_end = arrival + min(1.0, samples / max(wanted_fps, 1.0) + 0.2)
        while len(messages) < samples and self._clock() < window_end:
            try:
                message = take_message(connection.queue, window_end - self._clock())
            except ConnectionResetError:
                break
            if message is not None:
                messages.append(message)
        return width, height, measured_fps(messages, wanted_fps)

    def _next(self, deadline: float):
        return self._feed.take(deadline)

    def _close(self) -> None:
        self._feed.stop()
        self._feed = None


class DepthaiReplaySource(Source):
    """A video file played by depthai's own ``ReplayVideo`` node on the host, no device needed.

    ``width`` and ``height`` (both or neither) ask ``ReplayVideo`` to scale the frames; the
    ``properties`` report the size of the frames it delivers either way.

    ``pace=True`` plays at the file's rate into a non-blocking queue, as a camera would;
    ``pace=False`` plays as fast as the consumer reads, through a blocking queue (no drops).
    """

    def __init__(self, path: str, *, pace: bool = True, loop: bool = False,
                 width: int | None = None, height: int | None = None,
                 first_frame_timeout: float = 5.0, clock: Callable[[], float] = time.monotonic):
        super().__init__(clock=clock)
        self.spec = f"depthai-replay:{path}"
        self._path, self._pace, self._loop = path, pace, loop
        if (width is None) != (height is None):
            raise TypeError("depthai-replay: give both width and height, or neither")
        self._size = None if width is None else (int(width), int(height))
        self._first_frame_timeout = first_frame_timeout
        self._pipeline = None
        self._queue = None
        self._pending = None  # the first frame, read by open() to learn its size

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
        if self._size is not None:
            replay.setSize(*self._size)
        fps = fps if fps > 0 else 30.0
        replay.setFps(fps if self._pace else 10_000.0)  # ReplayVideo's own default is not the file's
        self._queue = replay.out.createOutputQueue(maxSize=2, blocking=not self._pace)
        pipeline.start()
        self._pipeline = pipeline
        try:
            first = first_frame(self._queue, self._first_frame_timeout, self._clock)
        except ConnectionResetError:
            first = None
        if first is None:
            self._close()
            raise SourceNotFound(f"depthai-replay: {self._path}: ReplayVideo delivered no frame")
        message, image, arrival = first
        self._pending = (image, arrival)  # handed out by the first read
        width, height = frame_size(message, image)
        return SourceProperties(width, height, fps, "BGR888i",
                                f"depthai ReplayVideo {self._path}")

    def _next(self, deadline: float):
        if self._pending is not None:
            pending, self._pending = self._pending, None
            return pending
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
        self._pipeline = self._queue = self._pending = None
