"""Reading a clip file frame by frame (or whole, for the few callers that need every pixel),
with clear errors for bad files.

Damaged files are common in a gallery (a recording cut by a power loss, a header that promises
more frames than exist). We decode what decodes and report the difference rather than fail.

:func:`open_clip` streams: a decoder thread reads ahead a bounded window of frames while the
caller turns each into what it needs (features, thumbnails), so decoding and that work overlap
on two cores and the full-size clip is never held. :func:`load_clip` keeps every frame, for
the callers that need random access to all of them.
"""
from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from capture.errors import CaptureError

MAX_SIDE = 8192  # pixels of a picture side: 8K fits; more is a typo (and gigabytes a frame)
VIDEO, META = "video.avi", "meta.json"  # a clip folder's video and side file (capture.partial)
WINDOW_BYTES = 32 << 20  # the decoded frames the reader may hold ahead of its caller


class ClipError(CaptureError, ValueError):
    """A clip that cannot be used; the message says what is wrong and what to do."""


@dataclass(frozen=True)
class ClipHeader:
    """What the container says before any frame is decoded."""

    path: str
    width: int
    height: int
    fps: float
    declared_frames: int  # what the container header claims (0 when it does not say)
    codec: str = "?"  # the FOURCC ("MJPG", "avc1")

    @property
    def intra_only(self) -> bool:
        """Every frame a key frame (MJPEG, as the library records): a seek to any frame costs
        one frame's decode, so frames can be read on demand instead of held."""
        return self.codec == "MJPG"

    @property
    def frame_bytes(self) -> int:
        return self.width * self.height * 3


@dataclass(frozen=True)
class LoadedClip:
    path: str
    frames: np.ndarray  # N x H x W x 3, BGR uint8
    fps: float
    declared_frames: int  # what the container header claims (0 when it does not say)

    @property
    def truncated(self) -> bool:
        return self.declared_frames > len(self.frames)

    def describe_truncation(self) -> str:
        return describe_truncation(self.path, self.declared_frames, len(self.frames))


def describe_truncation(path: str, declared: int, decoded: int) -> str:
    return (f"{path}: the header promises {declared} frames but only {decoded} decode; "
            f"using those")


def sane_fps(fps: float) -> float:
    """A container's frame rate, or 30 where it has none or a nonsense one (0, 90000): 30 is
    what cameras here deliver."""
    return fps if 0.5 <= fps <= 1000 else 30.0


def fourcc_text(value: float) -> str:
    """An OpenCV FOURCC property as text ("MJPG"), "?" when it is not one."""
    code = int(value)
    text = "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4))
    return text if text.isprintable() and text.strip() else "?"


class ClipReader:
    """An open clip: :attr:`header` at once, then :meth:`frames` once, in order.

    Use it as a context manager. A side over :data:`MAX_SIDE` is refused when the file is
    opened, before a frame is decoded. ``decoded`` counts the frames delivered so far."""

    def __init__(self, path: str):
        if not os.path.exists(path):
            raise ClipError(f"{path}: no such file; give the path of a video clip")
        if os.path.isdir(path):
            video = os.path.join(path, VIDEO)
            hint = f"; give its video, {video}" if os.path.isfile(video) else ""
            raise ClipError(f"{path}: is a folder, not a video file{hint}")
        self.decoded = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._cap = cv2.VideoCapture(path)
        if not self._cap.isOpened():
            self._cap.release()
            raise ClipError(f"{path}: not a video OpenCV can read (corrupt or unknown format)")
        cap = self._cap
        self.header = ClipHeader(path, int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                                 int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                                 sane_fps(float(cap.get(cv2.CAP_PROP_FPS) or 0.0)),
                                 max(0, int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)),
                                 fourcc_text(cap.get(cv2.CAP_PROP_FOURCC)))
        if max(self.header.width, self.header.height) > MAX_SIDE:
            self.close()
            raise ClipError(f"{path}: {self.header.width}x{self.header.height} pixels; a side "
                            f"may be at most {MAX_SIDE}: scale the clip down first")

    def __enter__(self) -> ClipReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def frames(self, max_frames: int | None = None) -> Iterator[np.ndarray]:
        """Each decodable frame (BGR uint8 H x W x 3), up to ``max_frames``; a decoder thread
        keeps at most ``WINDOW_BYTES`` of frames (at least one) ready ahead of the caller."""
        depth = max(1, WINDOW_BYTES // max(1, self.header.frame_bytes))
        ready: queue.Queue = queue.Queue(maxsize=depth)
        self._thread = threading.Thread(target=self._decode, args=(ready, max_frames),
                                        name="clip-decoder", daemon=True)
        self._thread.start()
        while True:
            item = ready.get()
            if item is None:
                break
            if isinstance(item, BaseException):
                raise item
            self.decoded += 1
            yield item

    def _decode(self, ready: queue.Queue, max_frames: int | None) -> None:
        try:
            count = 0
            while not self._stop.is_set() and (max_frames is None or count < max_frames):
                ok, img = self._cap.read()
                if not ok or img is None:
                    break
                count += 1
                self._offer(ready, img)
        except BaseException as exc:  # noqa: BLE001 - handed to the reading thread
            self._offer(ready, exc)
        finally:
            self._offer(ready, None)

    def _offer(self, ready: queue.Queue, item) -> None:
        """Queue ``item`` unless the reader is closed first (a caller that stopped reading
        never leaves this thread blocked on a full window)."""
        while not self._stop.is_set():
            try:
                ready.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self._cap.release()

    def no_frame(self) -> ClipError:
        return ClipError(f"{self.header.path}: no frame could be decoded; the file is empty or "
                         f"corrupt")


def open_clip(path: str) -> ClipReader:
    """Open ``path`` for streaming. Raises :class:`ClipError` for a missing file, a file OpenCV
    cannot open as video, or a picture side over :data:`MAX_SIDE`."""
    return ClipReader(path)


def load_clip(path: str, max_frames: int | None = None,
              progress: Callable[[int, int], None] | None = None) -> LoadedClip:
    """Decode every readable frame of ``path`` and hold them all; ``progress(done, declared)``
    hears of each frame when the container declares a frame count (a long clip takes seconds to
    decode). Prefer :func:`open_clip` where the frames can be used as they come.

    Raises :class:`ClipError` as :func:`open_clip` does, and for a file with no decodable frame.
    """
    with open_clip(path) as reader:
        declared = reader.header.declared_frames
        frames = []
        for img in reader.frames(max_frames):
            frames.append(img)
            if progress is not None and declared > 0:
                progress(len(frames), declared)
        if not frames:
            raise reader.no_frame()
        return LoadedClip(path=path, frames=np.stack(frames), fps=reader.header.fps,
                          declared_frames=declared)
