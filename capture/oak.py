"""OAK cameras through depthai v3, and the consumer a host-only replay pipeline shares.

Both sources are read by one consumer (:class:`_PipelineSource`): a :class:`capture.feed.LiveFeed`
over a :class:`_PipelineConnection`, which takes messages from a small output queue with
:func:`take_reading`: BGR888i ``ImgFrame`` objects, or, with depth, the ``MessageGroup`` of a
``Sync`` node pairing each colour frame with its depth (:func:`pair`). A closed queue
(``MessageQueue.QueueException``) means the pipeline is gone: on a device that is an unplug or
X_LINK error, and the feed rebuilds the pipeline with backoff. ``depthai-replay:PATH``
(:mod:`capture.oak_replay`, no device) goes through the same code, which is how the tests
exercise the OAK's pairing and reconnect; there a closed queue whose pipeline stopped by itself
is the end of the file.

Depth comes from a ``StereoDepth`` node on the two mono cameras, in millimetres, aligned to the
colour camera at the colour frame's size: on RVC2 devices (OAK-D, OAK-D Lite) by StereoDepth
itself (``setDepthAlign`` to the colour socket, ``setOutputSize``), on RVC4 devices (OAK 4) by an
``ImageAlign`` node fed with the colour output as ``inputAlignTo``.

depthai searches for 11 s by default when no device is there; we set ``DEPTHAI_SEARCH_TIMEOUT``
(milliseconds) short unless the user set it.

``properties`` describe what arrives, not what was asked for: ``open()`` waits for the first
``ImgFrame`` and takes width and height from its image (a camera may not offer the requested
size). The OAK source keeps the requested fps unless the device timestamps of its first few frames
show a rate more than 5 % off.
"""
from __future__ import annotations

import datetime
import os
import threading
import time
from collections.abc import Callable

import numpy as np

# depthai logs to stdout: its warnings (no USB in a container, ...) would mix into what a
# command prints, so it reports errors only unless the user chose a level.
os.environ.setdefault("DEPTHAI_LEVEL", "error")
import depthai as dai  # noqa: E402

from capture.errors import DeviceLost, EndOfStream, SourceNotFound, SourceStalled
from capture.feed import LiveFeed
from capture.source import Source, SourceProperties

COLOUR, DEPTH = "colour", "depth"  # the names of the paired streams in a Sync MessageGroup


def take_message(queue, timeout: float):
    """One message from ``queue`` within ``timeout`` s, or None; ConnectionResetError if closed."""
    try:
        return queue.get(datetime.timedelta(seconds=max(timeout, 0.0)))
    except dai.MessageQueue.QueueException as exc:
        raise ConnectionResetError(f"depthai queue closed ({exc})") from exc


def unpack(message):
    """A message as the feed takes it: the BGR image of an ``ImgFrame``, or (BGR image, uint16
    depth in mm) of a ``MessageGroup`` from :func:`pair`."""
    if isinstance(message, dai.MessageGroup):
        return message[COLOUR].getCvFrame(), message[DEPTH].getFrame()
    return message.getCvFrame()


def take_reading(queue, timeout: float):
    """One :func:`unpack` ed message from ``queue`` within ``timeout`` s, or None;
    ConnectionResetError if closed."""
    message = take_message(queue, timeout)
    return None if message is None else unpack(message)


def first_frame(queue, timeout: float, clock: Callable[[], float]):
    """(first message, its reading, arrival on ``clock``), or None if none came in time."""
    deadline = clock() + timeout
    while True:
        message = take_message(queue, min(deadline - clock(), 0.1))
        if message is not None:
            return message, unpack(message), clock()
        if clock() >= deadline:
            return None


def frame_size(message, reading) -> tuple[int, int]:
    """(width, height) delivered: the decoded image's, which the consumer gets; else the
    header's."""
    image = reading[0] if isinstance(reading, tuple) else reading
    if isinstance(image, np.ndarray) and image.ndim >= 2 and image.size:
        return int(image.shape[1]), int(image.shape[0])
    if isinstance(message, dai.MessageGroup):
        message = message[COLOUR]
    return int(message.getWidth()), int(message.getHeight())


def pair(pipeline, colour, depth, fps: float, *, on_host: bool = False,
         blocking: bool = False):
    """A ``Sync`` node grouping each colour frame with the depth frame taken with it (within half
    a frame period); its ``out`` delivers the ``MessageGroup`` objects :func:`unpack` reads.
    ``on_host`` for a pipeline without a device (a replay); ``blocking`` makes its inputs wait
    for a slow consumer instead of dropping the oldest frames (a replay that must lose none)."""
    sync = pipeline.create(dai.node.Sync)
    sync.setSyncThreshold(datetime.timedelta(seconds=0.5 / max(fps, 1.0)))
    sync.setRunOnHost(on_host)
    for name, output in ((COLOUR, colour), (DEPTH, depth)):
        sync.inputs[name].setBlocking(blocking)
        if blocking:  # what waits inside a pipeline is lost when a replay stops at its end
            sync.inputs[name].setMaxSize(1)
        output.link(sync.inputs[name])
    return sync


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


def check_depth_size(reading, width: int, height: int, name: str) -> None:
    """A paired reading's depth must cover the colour picture pixel for pixel; say so at open
    rather than reject every frame later."""
    if isinstance(reading, tuple) and reading[1].shape != (height, width):
        raise SourceNotFound(f"{name}: depth arrives at {reading[1].shape[1]}x"
                             f"{reading[1].shape[0]}, the colour at {width}x{height}; they must "
                             f"be the same size (choose a size the camera delivers as asked)")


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


_MONO_SIZE = (640, 400)  # the mono cameras' native 400p: StereoDepth's default, every OAK-D has it


class _PipelineConnection:
    """One started pipeline and its output queue, read by :class:`LiveFeed`'s reader thread.

    ``first`` is an image the probe already took from the queue; the first read hands it out.
    ``credits`` (a semaphore), when given, makes every read wait until the consumer has taken the
    previous frame, so a blocking replay queue loses nothing to the newest-frame-only feed;
    ``closing`` ends that wait. ``ended`` is set when a closed queue is the pipeline ending by
    itself (a ReplayVideo that reached the end of its file), not a lost device.
    """

    def __init__(self, device, pipeline, queue, *, first=None,
                 credits: threading.Semaphore | None = None,
                 closing: threading.Event | None = None, ended: threading.Event | None = None,
                 before_stop: Callable[[], None] | None = None):
        self.device, self.pipeline, self.queue = device, pipeline, queue
        self.first, self.credits, self.closing, self.ended = first, credits, closing, ended
        self.before_stop = before_stop  # what must end before the pipeline stops (host nodes)

    def read(self):
        if self.credits is not None:
            while not self.credits.acquire(timeout=0.05):
                if self.closing is not None and self.closing.is_set():
                    return None
        try:
            if self.first is not None:
                image, self.first = self.first, None
            else:
                image = take_reading(self.queue, 0.5)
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
        """Stop the pipeline and join its host threads before anything lets go of it.

        ``wait`` joins them with the GIL released. Left to the pipeline's destructor, the join
        happens with the GIL held, while a node thread that ends by dropping a message made in
        Python (the depth feeder's frames) needs the GIL to free it: the destructor then waits
        for ever, and so does every Python thread."""
        if self.before_stop is not None:
            self.before_stop()
        self.pipeline.stop()
        self.pipeline.wait()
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
                    options: dict, depth: bool = False) -> None:
        self._feed = LiveFeed(reconnect, shape, name=name, depth=depth, **options)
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


def aligned_depth(platform, pipeline, colour, socket, request: tuple[int, int, float]):
    """The output of stereo depth in mm aligned to ``colour`` (from camera ``socket``, asked for
    at ``request`` = (width, height, fps)) at its size, the way the device's ``platform`` does
    it."""
    width, height, fps = request
    left = pipeline.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_B)
    right = pipeline.create(dai.node.Camera).build(dai.CameraBoardSocket.CAM_C)
    stereo = pipeline.create(dai.node.StereoDepth).build(
        left.requestOutput(_MONO_SIZE, fps=fps), right.requestOutput(_MONO_SIZE, fps=fps),
        dai.node.StereoDepth.PresetMode.DEFAULT)
    stereo.setLeftRightCheck(True)  # holes where the two views disagree, not false depth
    if platform == dai.Platform.RVC4:
        align = pipeline.create(dai.node.ImageAlign)
        align.setOutputSize(width, height)
        stereo.depth.link(align.input)
        colour.link(align.inputAlignTo)
        return align.outputAligned
    stereo.setDepthAlign(socket)
    stereo.setOutputSize(width, height)
    return stereo.depth


class DepthaiSource(_PipelineSource):
    """A colour camera of an OAK device; ``device_id`` is a device id, a name or IP, or None.

    ``depth=True`` gives every frame its stereo depth (see the module's docstring); the device
    needs its two mono cameras on ``CAM_B`` and ``CAM_C``, as every OAK-D has.
    """

    def __init__(self, device_id: str | None = None, *, width: int = 1280, height: int = 720,
                 fps: float = 30.0, depth: bool = False, socket: str = "CAM_A",
                 search_timeout: float = 2.0,
                 stall_timeout: float = 3.0, backoff_initial: float = 0.5,
                 backoff_max: float = 10.0, clock: Callable[[], float] = time.monotonic):
        super().__init__(clock=clock)
        self.spec = f"depthai:{device_id}" if device_id else "depthai"
        self._device_id = device_id
        self._request = (int(width), int(height), float(fps))
        self._depth = bool(depth)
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
            if self._depth:
                depth = aligned_depth(device.getPlatform(), pipeline, output, self._socket,
                                      self._request)
                output = pair(pipeline, output, depth, fps).out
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
                         f"OAK {device_id}", self._feed_options, self._depth)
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
        message, reading, arrival = first
        width, height = frame_size(message, reading)
        check_depth_size(reading, width, height, f"OAK {device_id}")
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
