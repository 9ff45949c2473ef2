"""``depthai-replay:PATH``: a video file or a clip folder played by a host-only depthai pipeline.

No device is needed (``dai.Pipeline(False)``): colour comes from depthai's own ``ReplayVideo``
node; for a clip folder recorded with depth, a host node (:class:`_DepthFeeder`) sends with every
colour frame the clip's depth frame of the same index as a RAW16 ``ImgFrame`` carrying the colour
frame's timestamps, and the same ``Sync`` pairing the OAK uses (:func:`capture.oak.pair`, here run
on the host) groups them. The source is read by the OAK's own consumer
(:class:`capture.oak._PipelineSource`), so pairing, the feed and reconnects are tested without a
device.

What cannot be replayed without a device: the cameras, stereo matching (``StereoDepth`` is a
device node; a host-only pipeline refuses to create it) and the alignment of depth to colour
(``setDepthAlign`` happens inside StereoDepth; ``ImageAlign`` can run on the host but needs the
device's calibration). Recorded depth is already aligned, so replay feeds it in after them.

Known depthai behaviour: when a non-looping ``ReplayVideo`` reaches the end it stops the pipeline
and the queue is closed with its last (at most ``maxSize``) frames still inside; they are lost.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable

import cv2

from capture.clip_file import ClipError, sane_fps
from capture.depth_frames import depth_count, read_depth
from capture.errors import EndOfStream, SourceNotFound
from capture.oak import (
    _PipelineConnection,
    _PipelineSource,
    check_depth_size,
    dai,
    first_frame,
    frame_size,
    pair,
)
from capture.replay import ReplayedClip
from capture.source import SourceProperties


class _DepthFeeder(dai.node.ThreadedHostNode):
    """Forwards each colour frame and sends the recorded depth of the same index beside it
    (counting from the start again after the last of ``frames``, as a looping ReplayVideo does).

    A depth file that cannot be read stops the pipeline; ``error`` says why, so the source can
    tell that from the end of the file."""

    def __init__(self):
        super().__init__()
        self.input = self.createInput()
        self.input.setMaxSize(1)  # frames queued here are lost when the replay ends
        self.colour = self.createOutput()
        self.depth = self.createOutput()
        self.clip: str = ""
        self.frames = 0
        self.error: Exception | None = None
        self._halt = threading.Event()
        self._finished = threading.Event()

    def halt(self, timeout: float = 1.0) -> None:
        """Stop forwarding and wait until ``run`` has returned. Called before the pipeline is
        stopped: depthai's ``stop`` waits for this thread while holding the GIL, so a thread
        still running Python code (reading a depth file) could never finish, and closing the
        source would hang."""
        self._halt.set()
        self._finished.wait(timeout)

    def run(self) -> None:
        try:
            self._forward()
        finally:
            self._finished.set()

    def _forward(self) -> None:
        index = 0
        while self.isRunning() and not self._halt.is_set():
            try:  # polled, never a blocking wait inside depthai (see halt)
                colour = self.input.tryGet()
            except dai.MessageQueue.QueueException:
                return  # the pipeline is stopping
            if colour is None:
                time.sleep(0.0005)
                continue
            try:
                depth = read_depth(self.clip, index % self.frames)
            except ClipError as exc:
                self.error = exc
                self.stopPipeline()
                return
            message = dai.ImgFrame()
            message.setFrame(depth)
            message.setType(dai.ImgFrame.Type.RAW16)
            message.setWidth(depth.shape[1])
            message.setHeight(depth.shape[0])
            message.setSequenceNum(colour.getSequenceNum())
            message.setTimestamp(colour.getTimestamp())
            message.setTimestampDevice(colour.getTimestampDevice())
            index += 1
            if not (self._send(self.depth, message) and self._send(self.colour, colour)):
                return  # the pipeline is stopping

    def _send(self, output, message) -> bool:
        """Send without losing the frame, and without blocking inside depthai: a blocking
        ``send`` into the Sync's full (blocking) input waits holding the GIL, so the thread
        that would drain the Sync could never run, and closing the source would hang."""
        while self.isRunning() and not self._halt.is_set():
            if output.trySend(message):
                return True
            time.sleep(0.0005)  # the GIL free: the consumer takes the waiting frame
        return False


class DepthaiReplaySource(ReplayedClip, _PipelineSource):
    """A video file or clip folder played by depthai's own ``ReplayVideo`` node on the host.

    It is read by the same consumer as an OAK (:class:`_PipelineSource`: a :class:`LiveFeed` over
    a :class:`_PipelineConnection`), so the tests exercise the OAK's reconnect path: when the
    output queue closes while the pipeline still runs (what depthai does when a device is lost),
    the pipeline is rebuilt with backoff and the file plays again from its start, with indices
    and timestamps still monotonic; while it cannot be rebuilt (the file is gone) a read past its
    deadline raises ``DeviceLost`` and it keeps trying. A closed queue with the pipeline stopped
    by itself is the end of a non-looping file: ``EndOfStream``. A clip folder with depth gives
    every frame its depth (see the module's docstring).

    ``width`` and ``height`` (both or neither) ask ``ReplayVideo`` to scale the frames; the
    ``properties`` report the size of the frames it delivers either way. Recorded depth is never
    scaled (that would invent depth between a near and a far pixel), so a clip with depth
    refuses them.

    ``pace=True`` plays at the file's rate into a non-blocking queue, as a camera would (a slow
    consumer gets the newest frame; ``stall_timeout`` s without one rebuilds the pipeline);
    ``pace=False`` plays as fast as the consumer reads, through a blocking queue (no drops: each
    frame is fetched only once the previous one was taken, so there is no stall watchdog).
    """

    scheme = "depthai-replay"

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
        self._video = path
        self._feeder: _DepthFeeder | None = None

    def _connect(self) -> _PipelineConnection:
        """A started host-only pipeline playing the file from its start."""
        if self._ended is not None and self._ended.is_set():
            raise EndOfStream(f"{self.spec}: played to its end")
        self._resolve()
        pipeline = dai.Pipeline(False)
        replay = pipeline.create(dai.node.ReplayVideo)
        replay.setReplayVideoFile(self._video)
        replay.setOutFrameType(dai.ImgFrame.Type.BGR888i)
        replay.setLoop(self._loop)
        if self._size is not None:
            replay.setSize(*self._size)
        # ReplayVideo's own default rate is not the file's
        replay.setFps(self._fps if self._pace else 10_000.0)
        output = replay.out
        if self._depth_clip is not None:
            self._feeder = pipeline.create(_DepthFeeder)
            self._feeder.clip = self._depth_clip
            self._feeder.frames = depth_count(self._depth_clip)
            replay.out.link(self._feeder.input)
            output = pair(pipeline, self._feeder.colour, self._feeder.depth, self._fps,
                          on_host=True, blocking=not self._pace).out
        queue = output.createOutputQueue(maxSize=2, blocking=not self._pace)
        pipeline.start()
        return _PipelineConnection(None, pipeline, queue, credits=self._credits,
                                   closing=self._closing, ended=self._ended,
                                   before_stop=self._feeder.halt if self._feeder else None)

    def _next(self, deadline: float):
        try:
            return super()._next(deadline)
        except EndOfStream:
            if self._feeder is not None and self._feeder.error is not None:
                raise ClipError(f"{self.spec}: {self._feeder.error}") from self._feeder.error
            raise

    def _open(self) -> SourceProperties:
        self._resolve()
        if self._depth_clip is not None and self._size is not None:
            raise ClipError(f"depthai-replay: {self._path} has depth, which is never scaled; "
                            f"leave width and height out")
        cap = cv2.VideoCapture(self._video)
        width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        cap.release()
        if width <= 0 or height <= 0:
            raise SourceNotFound(f"depthai-replay: {self._video}: not a readable video")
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
        message, reading, _ = first
        connection.first = reading  # handed out by the first read
        width, height = frame_size(message, reading)
        name = f"depthai ReplayVideo {self._path}"
        try:
            check_depth_size(reading, width, height, name)
        except SourceNotFound:
            connection.close()
            raise
        self._start_feed(connection, (height, width, 3), self._connect, name, self._feed_options,
                         self.has_depth)
        return SourceProperties(width, height, self._fps, "BGR888i", name)


# pace=False waits for the consumer, which may pause for as long as it likes
_NO_WATCHDOG = 1e6
