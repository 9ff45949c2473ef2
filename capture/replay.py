"""A clip file played as if it were a camera.

The rest of the system cannot tell a file from a camera: the same ``read(timeout)`` with a
deadline, frames paced at the clip's own rate (or as fast as possible, for tests and analysis),
and optionally looping forever, which is what a demo without a camera needs.

``PATH`` is a video file or a clip folder of the library (its ``video.avi``); a clip folder
recorded with depth replays its depth too, each frame carrying the depth of its index, so what
a depth camera recorded plays back as that camera delivered it.
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable

import cv2

from capture.clip_file import ClipError, fourcc_text, sane_fps
from capture.depth_frames import read_depth
from capture.errors import EndOfStream, SourceNotFound, SourceStalled
from capture.library import read_clip
from capture.source import Source, SourceProperties


class ReplayedClip:
    """What the two replays share (``replay:`` through OpenCV, ``depthai-replay:`` through
    depthai's ReplayVideo): ``PATH`` is a video file or a library clip folder, checked and
    resolved under the spec's ``scheme``, and a folder recorded with depth gives every frame
    its depth. The replay sets ``_path`` (as given) and ``_video`` (the file until resolved)."""

    scheme = ""
    _depth_clip: str | None = None  # the clip folder whose depth frames are replayed

    @classmethod
    def from_spec(cls, argument: str, **options):
        return cls(argument, **options)

    @classmethod
    def problem(cls, argument: str) -> str | None:
        return replay_problem(argument, cls.scheme)

    @property
    def has_depth(self) -> bool:
        """True once open when every frame carries depth (a clip folder recorded with it)."""
        return self._depth_clip is not None

    def _resolve(self) -> None:
        """Find the video to play and the depth beside it, as they are now on disk."""
        self._video, self._depth_clip = replayed_files(self._path, self.scheme)


class ClipReplaySource(ReplayedClip, Source):
    scheme = "replay"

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
        self._video = path

    def _open(self) -> SourceProperties:
        self._resolve()
        self._cap = cv2.VideoCapture(self._video)
        if not self._cap.isOpened():
            self._cap.release()
            raise ClipError(f"replay: {self._video}: not a video OpenCV can read")
        fps = float(self._cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self._fps = sane_fps(fps)
        codec = fourcc_text(self._cap.get(cv2.CAP_PROP_FOURCC))
        self._due = self._clock()
        self._played = 0
        return SourceProperties(int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
                                int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                                self._fps, f"file:{codec}", self._video)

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
            if not ok:  # OpenCV seeks no clip of one frame back to it: open the file again
                self._cap.release()
                self._cap = cv2.VideoCapture(self._video)
                ok, image = self._cap.read()
            if not ok:
                raise ClipError(f"replay: {self._path}: cannot seek back to the start to loop")
        self._played += 1
        if self._depth_clip is not None:
            return image, self._clock(), read_depth(self._depth_clip, self._played - 1)
        return image, self._clock()

    def _close(self) -> None:
        self._cap.release()
        self._cap = None


def replayed_files(path: str, scheme: str) -> tuple[str, str | None]:
    """(the video to play, the clip folder whose depth goes with it or None) for ``path``, a
    video file or a library clip folder; SourceNotFound or ClipError saying what is wrong."""
    if os.path.isfile(path):
        return path, None
    if not os.path.isdir(path):
        raise SourceNotFound(f"{scheme}: {path}: no such file or folder; give a video file or "
                             f"a clip folder")
    try:
        clip = read_clip(path)
    except ClipError as exc:
        raise ClipError(f"{scheme}: {path} is a folder but not a whole clip: {exc}") from exc
    return clip.video, (clip.folder if clip.has_depth else None)


def replay_problem(path: str, scheme: str) -> str | None:
    """Why ``path`` cannot be replayed (no such file or folder, a folder that is no whole
    clip), or None."""
    try:
        replayed_files(os.path.expanduser(path), scheme)
    except (SourceNotFound, ClipError) as exc:
        return str(exc)
    return None
