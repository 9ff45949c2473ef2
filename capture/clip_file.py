"""Reading a whole clip file into memory, with clear errors for bad files.

Damaged files are common in a gallery (a recording cut by a power loss, a header that promises
more frames than exist). We decode what decodes and report the difference rather than fail.
"""
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from capture.errors import CaptureError


class ClipError(CaptureError, ValueError):
    """A clip that cannot be used; the message says what is wrong and what to do."""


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
        return (f"{self.path}: the header promises {self.declared_frames} frames but only "
                f"{len(self.frames)} decode; using those")


def sane_fps(fps: float) -> float:
    """A container's frame rate, or 30 where it has none or a nonsense one (0, 90000): 30 is
    what cameras here deliver."""
    return fps if 0.5 <= fps <= 1000 else 30.0


def fourcc_text(value: float) -> str:
    """An OpenCV FOURCC property as text ("MJPG"), "?" when it is not one."""
    code = int(value)
    text = "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4))
    return text if text.isprintable() and text.strip() else "?"


def load_clip(path: str, max_frames: int | None = None,
              progress: Callable[[int, int], None] | None = None) -> LoadedClip:
    """Decode every readable frame of ``path``; ``progress(done, declared)`` hears of each frame
    when the container declares a frame count (a long clip takes seconds to decode).

    Raises :class:`ClipError` for a missing file, a file OpenCV cannot open as video, or a file
    with no decodable frame.
    """
    if not os.path.exists(path):
        raise ClipError(f"{path}: no such file; give the path of a video clip")
    if os.path.isdir(path):
        raise ClipError(f"{path}: is a folder, not a video file")
    cap = cv2.VideoCapture(path)
    try:
        if not cap.isOpened():
            raise ClipError(f"{path}: not a video OpenCV can read (corrupt or unknown format)")
        fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        declared = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        frames = []
        while max_frames is None or len(frames) < max_frames:
            ok, img = cap.read()
            if not ok or img is None:
                break
            frames.append(img)
            if progress is not None and declared > 0:
                progress(len(frames), declared)
    finally:
        cap.release()
    if not frames:
        raise ClipError(f"{path}: no frame could be decoded; the file is empty or corrupt")
    return LoadedClip(path=path, frames=np.stack(frames), fps=sane_fps(fps),
                      declared_frames=declared)
