"""A clip file through the per-frame makers in one decode: features, thumbnails, small frames.

Each frame is turned into what its consumers need (the features, the visibility thumbnails,
a small copy for velocities and regions) as it is decoded, at the size each needs, and then
dropped: the memory of an analysis is the features (N x F float32), the N x N costs and a
bounded window of decoded frames, never frames x full pixels. What would not fit this machine
is refused before the first frame is decoded, in one line with the estimate.

The frames themselves are kept only for a caller that asks (``keep_frames``: the commands that
still need random access to every full-size pixel, such as rendering a clip they hold).
"""
from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from capture.clip_file import WINDOW_BYTES, ClipHeader, describe_truncation, open_clip
from installation.errors import UserError
from installation.texture.distance import GRAM_BLOCK
from installation.texture.features import STRIP_BYTES, FeatureMaker
from installation.texture.visibility import THUMB, thumbnail

PROGRAM_BYTES = 200 << 20  # the interpreter, numpy, OpenCV, scipy and HiGHS, resident
COST_BYTES = 48  # per entry of N x N: distances, filtered costs, future cost, probabilities


@dataclass
class StreamedClip:
    """What one decode of a clip made. ``frames`` is None unless they were asked to be kept."""

    header: ClipHeader
    features: np.ndarray  # N x F float32
    thumbs: np.ndarray | None = None  # N x (64 48 3) float32, for jump visibility
    small: np.ndarray | None = None  # N x h x w x 3 uint8, shrunk to about ``small_width``
    frames: np.ndarray | None = None  # N x H x W x 3 uint8, only with ``keep_frames``

    @property
    def path(self) -> str:
        return self.header.path

    @property
    def fps(self) -> float:
        return self.header.fps

    @property
    def size(self) -> tuple[int, int]:
        return self.header.width, self.header.height

    def __len__(self) -> int:
        return len(self.features)

    @property
    def truncated(self) -> bool:
        return self.header.declared_frames > len(self)

    def describe_truncation(self) -> str:
        return describe_truncation(self.path, self.header.declared_frames, len(self))


def available_memory() -> int:
    """Bytes this machine can give without swapping (MemAvailable), else its physical memory."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def analysis_bytes(n: int, header: ClipHeader, feature_len: int, thumb_len: int,
                   row_bytes: int) -> dict[str, int]:
    """The peak memory of analysing ``n`` frames, by part: the costs (N x N), the features
    with their centred copy and float64 Gram blocks, the thumbnails with their distances,
    what is kept per frame (``row_bytes``), the decoding window and the program itself."""
    return {
        "N x N costs": COST_BYTES * n * n,
        "features": n * feature_len * 8 + 2 * min(n, GRAM_BLOCK) * feature_len * 8,
        "thumbnails": n * thumb_len * 8 + 4 * n * n if thumb_len else 0,
        "kept frames": n * row_bytes,
        "window": WINDOW_BYTES + 2 * header.frame_bytes + STRIP_BYTES,
        "program": PROGRAM_BYTES,
    }


def check_fits(n: int, header: ClipHeader, feature_len: int, thumb_len: int,
               row_bytes: int) -> None:
    """Refuse, in one line with the estimate, an analysis that would not fit this machine."""
    parts = analysis_bytes(n, header, feature_len, thumb_len, row_bytes)
    need, free = sum(parts.values()), available_memory()
    if need > free:
        top = sorted(parts.items(), key=lambda kv: -kv[1])[:2]
        raise UserError(
            f"{header.path}: analysing {n:,} frames of {header.width}x{header.height} needs "
            f"about {need / 2**30:.1f} GiB ({', '.join(f'{k} {v / 2**30:.1f}' for k, v in top)}"
            f"), this machine has {free / 2**30:.1f} GiB free: analyse a shorter clip")


class Rows:
    """Rows of one shape filled one at a time into a buffer sized from the declared frame
    count, grown by half again when a header under-declares (each growth checked to fit)."""

    def __init__(self, capacity: int, grow: Callable[[int], None]):
        self._capacity = max(1, capacity)
        self._grow = grow
        self._buf: np.ndarray | None = None
        self.count = 0

    def add(self, row: np.ndarray) -> None:
        if self._buf is None:
            self._buf = np.empty((self._capacity,) + row.shape, row.dtype)
        elif self.count == len(self._buf):
            bigger = len(self._buf) + max(1, len(self._buf) // 2)
            self._grow(bigger)
            buf = np.empty((bigger,) + self._buf.shape[1:], self._buf.dtype)
            buf[:self.count] = self._buf
            self._buf = buf
        self._buf[self.count] = row
        self.count += 1

    def result(self) -> np.ndarray:
        """The rows added (a view where the buffer was sized right: no copy)."""
        return self._buf[:self.count]


def stream_clip(path: str, feature_width: int, *, thumbs: bool = False,
                small_width: int | None = None, keep_frames: bool = False,
                progress: Callable[[int, int], None] | None = None) -> StreamedClip:
    """Decode ``path`` once, making each frame's features (and, as asked, its thumbnail, a copy
    shrunk by a whole factor to about ``small_width``, the frame itself) as it comes.
    ``progress(done, declared)`` hears of each frame when the container declares a count.

    Raises :class:`capture.ClipError` for a file that is missing, unreadable, has no frame or a
    side over 8192 px, and :class:`UserError` where the analysis would not fit in memory."""
    with open_clip(path) as reader:
        header = reader.header
        make = FeatureMaker(header.width, header.height, feature_width)
        fw, fh = make.size
        shared = (make.size == THUMB and fw * make.factor == header.width
                  and fh * make.factor == header.height)  # the thumbnail is the features
        shrink = None
        if small_width is not None:
            f = max(1, round(header.width / small_width))
            shrink = (header.width // f, header.height // f) if f > 1 else None
        small_bytes = 0 if small_width is None else (
            header.frame_bytes if shrink is None else shrink[0] * shrink[1] * 3)
        row_bytes = small_bytes + (header.frame_bytes if keep_frames else 0)
        feature_len = fw * fh * 3
        thumb_len = THUMB[0] * THUMB[1] * 3 if thumbs and not shared else 0

        def fits(n: int) -> None:
            check_fits(n, header, feature_len, thumb_len, row_bytes)

        declared = header.declared_frames
        fits(max(declared, 1))
        rows = {k: Rows(declared, fits) for k in ("features", "thumbs", "small", "frames")}
        for frame in reader.frames():
            small = make.shrunk(frame)
            rows["features"].add(make(frame, small))
            if thumbs and not shared:
                rows["thumbs"].add(thumbnail(frame))
            if small_width is not None:
                rows["small"].add(frame if shrink is None else
                                  cv2.resize(frame, shrink, interpolation=cv2.INTER_AREA))
            if keep_frames:
                rows["frames"].add(frame)
            if progress is not None and declared > 0:
                progress(reader.decoded, declared)
        if reader.decoded == 0:
            raise reader.no_frame()
    features = rows["features"].result()
    return StreamedClip(
        header, features,
        thumbs=(features if shared else rows["thumbs"].result()) if thumbs else None,
        small=rows["small"].result() if small_width is not None else None,
        frames=rows["frames"].result() if keep_frames else None)
