"""A clip file played as if it were a camera.

The rest of the system cannot tell a file from a camera: the same ``read(timeout)`` with a
deadline, frames paced at the clip's own rate (or as fast as possible, for tests and analysis),
and optionally looping forever, which is what a demo without a camera needs.
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable

import cv2

from capture.clip_file import ClipError, fourcc_text, sane_fps
from capture.errors import EndOfStream, SourceNotFound, SourceStalled
from capture.source import Source, SourceProperties


class ClipReplaySource(Source):
    def __init__(self, path: str, *, pace: bool = True, loop: bool = False,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        super().__init__(clock=clock)
        self.spec = f"replay:{path}"
        self._path, self._pace, self._loop = path, pace, loop
        self._sleep = sleep
        self._cap = None
        self._fps = 30.0
        self._due = 0.0  # when the next frame is due, on ``clock``
        self._played = 0  # frames decoded in the current pass

    @classmethod
    def from_spec(cls, argument: str, **options) -> "ClipReplaySource":
        return cls(argument, **options)

    def _open(self) -> SourceProperties:
        if not os.path.isfile(self._path):
            raise SourceNotFound(f"replay: {self._path}: no such file; give a video clip")
        self._cap = cv2.VideoCapture(self._path)
        if not self._cap.isOpened():
            self._cap.release()
            raise ClipError(f"replay: {self._path}: not a video OpenCV can read")
        fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self._fps = sane_fps(fps)
        codec = fourcc_text(self._cap.get(cv2.CAP_PROP_FOURCC))
        self._due = self._clock()
        self._played = 0
        return SourceProperties(int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                                int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                                self._fps, f"file:{codec}", self._path)

    def _next(self, deadline: float):
        if self._pace:
            if self._due > deadline:
                self._sleep(max(deadline - self._clock(), 0.0))
                raise SourceStalled(f"replay {self._path}: next frame due after the deadline")
            self._sleep(max(self._due - self._clock(), 0.0))
            self._due += 1.0 / self._fps
        ok, image = self._cap.read()
        if not ok:
            if not (self._loop and self._played):
                raise EndOfStream(f"{self._path}: end of clip after {self._played} frames")
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            self._played = 0
            ok, image = self._cap.read()
            if not ok:
                raise ClipError(f"replay: {self._path}: cannot seek back to the start to loop")
        self._played += 1
        return image, self._clock()

    def _close(self) -> None:
        self._cap.release()
        self._cap = None
