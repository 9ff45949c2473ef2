"""OAK cameras through depthai v3, and the same consumer on a host-only replay pipeline.

Both sources are read by one consumer (:class:`_PipelineSource`): a :class:`capture.feed.LiveFeed`
over a :class:`_PipelineConnection`, which takes BGR888i ``ImgFrame`` messages from a small output
queue with :func:`take_image`. A closed queue (``MessageQueue.QueueException``) means the pipeline
is gone: on a device that is an unplug or X_LINK error, and the feed rebuilds the pipeline with
backoff. ``depthai-replay:PATH`` (``dai.Pipeline(False)`` + ``ReplayVideo``, no device) goes through
the same code, which is how the tests exercise the OAK's reconnect; there a closed queue whose
pipeline stopped by itself is the end of the file. depthai searches for 11 s by default when no
device is there; we set ``DEPTHAI_SEARCH_TIMEOUT`` (milliseconds) short unless the user set it.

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
import threading
import time
from collections.abc import Callable

import cv2
import numpy as np

# depthai logs to stdout: its warnings (no USB in a container, ...) would mix into what a
# command prints, so it reports errors only unless the user chose a level.
os.environ.setdefault("DEPTHAI_LEVEL", "error")
import depthai as dai  # noqa: E402

from capture.clip_file import sane_fps
from capture.errors import DeviceLost, EndOfStream, SourceNotFound, SourceStalled
from capture.feed import LiveFeed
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
    """One started pipeline and its output queue, read by :class:`LiveFeed`'s reader thread.

    ``first`` is an image the probe already took from the queue; the first read hands it out.
    ``credits`` (a semaphore), when given, makes every read wait until the consumer has taken the
    previous frame, so a blocking replay queue loses nothing to the newest-frame-only feed;
    ``closing`` ends that wait. ``ended`` is set when a closed queue is the pipeline ending by
    itself (a ReplayVideo that reached the end of its file), not a lost device.
    """

    def __init__(self, device, pipeline, queue, *, first: np.ndarray | None = None,
                 credits: threading.Semaphore | None = None,
                 closing: threading.Event | None = None, ended: threading.Event | None = None):
        self.device, self.pipeline, self.queue = device, pipeline, queue
        self.first, self.credits, self.closing, self.ended = first, credits, closing, ended

    def read(self):
        if self.credits is not None:
            while not self.credits.acquire(timeout=0.05):
                if self.closing is not None and self.closing.is_set():
                    return None
        try:
            if self.first is not None:
                image, self.first = self.first, None
            else:
                image = take_image(self.queue, 0.5)
        except ConnectionResetError:
            self._give_back()
            if self.ended is not None and self._stopped_by_itself():
                self.ended.set()
            raise
        if image is None:
            self._give_back()
        return image

    def _give_back(self) -> None:
        if self.credits is not None:
            self.credits.release()

    def _stopped_by_itself(self, wait: float = 0.5) -> bool:
        """ReplayVideo at the end of its file stops the pipeline; a lost queue leaves it running."""
        end = time.monotonic() + wait
        while self.pipeline.isRunning():
            if time.monotonic() >= end:
                return False
            time.sleep(0.01)
        return True

    def close(self) -> None:
        self.pipeline.stop()
        if self.device is not None:
            self.device.close()


class _PipelineSource(Source):
    """What both depthai sources share: a :class:`LiveFeed` over :class:`_PipelineConnection`
    objects, reconnected with backoff after an X_LINK error or a closed queue."""

    _feed: LiveFeed | None = None
    _ended: threading.Event | None = None  # set when a finite pipeline has played to its end
    _credits: threading.Semaphore | None = None  # one per frame the consumer may be handed
    _closing: threading.Event | None = None

    @property
    def feed(self) -> LiveFeed | None:
        """Counters (reconnects, dropped) for monitoring."""
        return self._feed

    def _start_feed(self, connection: _PipelineConnection, shape: tuple[int, int, int],
                    reconnect: Callable[[], _PipelineConnection], name: str,
                    options: dict) -> None:
        self._feed = LiveFeed(reconnect, shape, name=name, **options)
        self._feed.start(connection)

    def _next(self, deadline: float):
        if self._ended is None:
            return self._give(self._feed.take(deadline))
        while True:  # wait in short slices so that the end of a file is seen at once
            try:
                return self._give(self._feed.take(min(deadline, self._clock() + 0.05)))
            except (SourceStalled, DeviceLost):
                if self._ended.is_set():
                    try:  # the last frame may have arrived just before the queue closed
                        return self._give(self._feed.take(self._clock()))
                    except (SourceStalled, DeviceLost):
                        raise EndOfStream(f"{self.spec}: end of replay") from None
                if self._clock() >= deadline:
                    raise

    def _give(self, taken):
        if self._credits is not None:
            self._credits.release()  # the reader may fetch the next frame
        return taken

    def _close(self) -> None:
        if self._closing is not None:
            self._closing.set()
        self._feed.stop()
        self._feed = None


class DepthaiSource(_PipelineSource):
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
        self._start_feed(connection, (height, width, 3), lambda: self._connect()[0],
                         f"OAK {device_id}", self._feed_options)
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


class DepthaiReplaySource(_PipelineSource):
    """A video file played by depthai's own ``ReplayVideo`` node on the host, no device needed.

    It is read by the same consumer as an OAK (:class:`_PipelineSource`: a :class:`LiveFeed` over
    a :class:`_PipelineConnection`), so the tests exercise the OAK's reconnect path: when the
    output queue closes while the pipeline still runs (what depthai does when a device is lost),
    the pipeline is rebuilt with backoff and the file plays again from its start, with indices
    and timestamps still monotonic; while it cannot be rebuilt (the file is gone) a read past its
    deadline raises ``DeviceLost`` and it keeps trying. A closed queue with the pipeline stopped
    by itself is the end of a non-looping file: ``EndOfStream``.

    ``width`` and ``height`` (both or neither) ask ``ReplayVideo`` to scale the frames; the
    ``properties`` report the size of the frames it delivers either way.

    ``pace=True`` plays at the file's rate into a non-blocking queue, as a camera would (a slow
    consumer gets the newest frame; ``stall_timeout`` s without one rebuilds the pipeline);
    ``pace=False`` plays as fast as the consumer reads, through a blocking queue (no drops: each
    frame is fetched only once the previous one was taken, so there is no stall watchdog).
    """

    def __init__(self, path: str, *, pace: bool = True, loop: bool = False,
                 width: int | None = None, height: int | None = None,
                 first_frame_timeout: float = 5.0, stall_timeout: float = 3.0,
                 backoff_initial: float = 0.1, backoff_max: float = 2.0,
                 clock: Callable[[], float] = time.monotonic):
        super().__init__(clock=clock)
        self.spec = f"depthai-replay:{path}"
        self._path, self._pace, self._loop = path, pace, loop
        if (width is None) != (height is None):
            raise TypeError("depthai-replay: give both width and height, or neither")
        self._size = None if width is None else (int(width), int(height))
        self._first_frame_timeout = first_frame_timeout
        self._feed_options = dict(stall_timeout=stall_timeout if pace else _NO_WATCHDOG,
                                  backoff_initial=backoff_initial, backoff_max=backoff_max,
                                  clock=clock)
        self._fps = 30.0

    @classmethod
    def from_spec(cls, argument: str, **options) -> "DepthaiReplaySource":
        return cls(argument, **options)

    def _connect(self) -> _PipelineConnection:
        """A started host-only pipeline playing the file from its start."""
        if self._ended is not None and self._ended.is_set():
            raise EndOfStream(f"{self.spec}: played to its end")
        if not os.path.isfile(self._path):
            raise SourceNotFound(f"depthai-replay: {self._path}: no such file")
        pipeline = dai.Pipeline(False)
        replay = pipeline.create(dai.node.ReplayVideo)
        replay.setReplayVideoFile(self._path)
        replay.setOutFrameType(dai.ImgFrame.Type.BGR888i)
        replay.setLoop(self._loop)
        if self._size is not None:
            replay.setSize(*self._size)
        # ReplayVideo's own default rate is not the file's
        replay.setFps(self._fps if self._pace else 10_000.0)
        queue = replay.out.createOutputQueue(maxSize=2, blocking=not self._pace)
        pipeline.start()
        return _PipelineConnection(None, pipeline, queue, credits=self._credits,
                                   closing=self._closing, ended=self._ended)

    def _open(self) -> SourceProperties:
        if not os.path.isfile(self._path):
            raise SourceNotFound(f"depthai-replay: {self._path}: no such file")
        cap = cv2.VideoCapture(self._path)
        width, height = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        cap.release()
        if width <= 0 or height <= 0:
            raise SourceNotFound(f"depthai-replay: {self._path}: not a readable video")
        self._fps = sane_fps(fps)
        self._ended = None if self._loop else threading.Event()
        self._credits = None if self._pace else threading.Semaphore(1)
        self._closing = threading.Event()
        connection = self._connect()
        try:
            first = first_frame(connection.queue, self._first_frame_timeout, self._clock)
        except ConnectionResetError:
            first = None
        if first is None:
            connection.close()
            raise SourceNotFound(f"depthai-replay: {self._path}: ReplayVideo delivered no frame")
        message, image, _ = first
        connection.first = image  # handed out by the first read
        width, height = frame_size(message, image)
        name = f"depthai ReplayVideo {self._path}"
        self._start_feed(connection, (height, width, 3), self._connect, name, self._feed_options)
        return SourceProperties(width, height, self._fps, "BGR888i", name)


# pace=False waits for the consumer, which may pause for as long as it likes
_NO_WATCHDOG = 1e6
