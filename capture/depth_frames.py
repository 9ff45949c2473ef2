"""A clip's depth: one 16-bit PNG per video frame, and the crash-safe writer that records them.

``CLIP/depth/NNNNNN.png`` (6 digits, from 0, the same index as the video frame) holds the
distance in millimetres of every pixel of that frame, 0 where the stereo pair measured nothing.
PNG because it is lossless for 16-bit single-channel images, and one file per frame because a
crash can then only tear the newest file, never the ones before it.

The writer never leaves a torn file under a final name: each frame is written to
``NNNNNN.png.tmp`` and renamed; ``sync()`` fsyncs what was written since the last sync, then
the folder. After a crash :func:`whole_count` counts the frames that survived (contiguous from
0, each a complete PNG) and :func:`trim` removes the rest, so a recovery can make the video and
the depth the same length.
"""
from __future__ import annotations

import os
import re
from collections.abc import Callable

import cv2
import numpy as np

from capture.clip_file import ClipError
from capture.durable import discard, fsync_dir

DEPTH_DIR = "depth"
UNITS = "mm"
_NAME = re.compile(r"^(\d{6})\.png$")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # the IEND chunk every complete PNG ends with
# Lossless whatever the settings; these are the fastest that still compress: stereo noise
# leaves little for LZ77 to find, so Huffman codes of the row differences (the SUB filter) do
# as well as zlib level 1 (about 1 MB for 1280x720) in less than half the time (18 against 42 ms
# on the benchmark machine; see benchmarks/capture.py), which a 30 fps recording needs
_PNG_FAST = [cv2.IMWRITE_PNG_COMPRESSION, 1,
             cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
             cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_SUB]


class NoDepth(ClipError):
    """A depth feature was asked of a clip recorded without depth."""


def depth_folder(clip_dir: str | os.PathLike) -> str:
    return os.path.join(os.fspath(clip_dir), DEPTH_DIR)


def frame_path(clip_dir: str | os.PathLike, index: int) -> str:
    return os.path.join(depth_folder(clip_dir), f"{int(index):06d}.png")


def _indices(clip_dir) -> set[int]:
    try:
        names = os.listdir(depth_folder(clip_dir))
    except (FileNotFoundError, NotADirectoryError):
        return set()
    return {int(m.group(1)) for name in names if (m := _NAME.match(name))}


def depth_count(clip_dir: str | os.PathLike) -> int:
    """How many depth frames the clip has: those numbered 0, 1, ... without a gap (listing only,
    nothing is read, so a library scan can afford it)."""
    present = _indices(clip_dir)
    count = 0
    while count in present:
        count += 1
    return count


def depth_problem(clip_dir: str | os.PathLike, frames: int) -> str | None:
    """What is wrong with the depth of a clip of ``frames`` video frames, for a person: how
    many depth frames are there and the first one missing (or past the last video frame);
    None when there is exactly one per video frame."""
    present = _indices(clip_dir)
    missing = next((i for i in range(frames) if i not in present), None)
    extra = min((i for i in present if i >= frames), default=None)
    if missing is None and extra is None:
        return None
    first = (f"{missing:06d}.png is missing" if missing is not None else
             f"{extra:06d}.png is past the last video frame")
    return f"{frames} depth frames declared, {len(present)} found ({first})"


def has_depth(clip_dir: str | os.PathLike) -> bool:
    return depth_count(clip_dir) > 0


def require_depth(clip_dir: str | os.PathLike) -> None:
    """Raise :class:`NoDepth`, saying what to do, unless the clip has depth."""
    if not has_depth(clip_dir):
        raise NoDepth(f"{os.fspath(clip_dir)}: the clip has no depth; record it with an OAK "
                      f"camera with [camera] depth = true")


def decode_depth(data: bytes, where: str) -> np.ndarray:
    """A depth PNG's bytes as (H, W) uint16 millimetres; ClipError naming ``where`` if it is not
    one (torn, 8-bit, colour)."""
    # an empty buffer is not None but an OpenCV assertion: a zero-byte file is torn too
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None:
        raise ClipError(f"{where}: not a readable PNG (torn or corrupt); remove the clip or "
                        f"restore it from a backup")
    if image.dtype != np.uint16 or image.ndim != 2:
        raise ClipError(f"{where}: a depth frame must be a 16-bit single-channel PNG in mm, "
                        f"this is {image.dtype} with shape {image.shape}")
    return image


def read_depth(clip_dir: str | os.PathLike, index: int,
               size: tuple[int, int] | None = None) -> np.ndarray:
    """Depth frame ``index`` of the clip: (H, W) uint16 millimetres, 0 = no measurement.
    ``size`` (W, H) is the clip's picture, which the frame must match (a ClipError naming both
    otherwise): a depth frame of another size cannot lie under the colour frame's pixels."""
    path = frame_path(clip_dir, index)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        require_depth(clip_dir)
        raise ClipError(f"{path}: no depth frame {index}; the clip has {len(_indices(clip_dir))}"
                        " depth frames") from None
    depth = decode_depth(data, path)
    if size is not None and depth.shape != (size[1], size[0]):
        raise ClipError(f"{path}: a depth frame of {depth.shape[1]}x{depth.shape[0]} under a "
                        f"{size[0]}x{size[1]} video; remove the clip or restore it from a backup")
    return depth


def encode_depth(depth: np.ndarray) -> bytes:
    """(H, W) uint16 millimetres as PNG bytes (lossless)."""
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise ValueError(f"depth must be (H, W) uint16 millimetres, not {depth.dtype} "
                         f"{depth.shape}")
    ok, data = cv2.imencode(".png", depth, _PNG_FAST)
    if not ok:
        raise RuntimeError("PNG encoding of a depth frame failed")
    return data.tobytes()


def _whole_png(path: str) -> bool:
    """A complete PNG file: the signature first and the IEND chunk last (what a crash, a power
    cut or a full disk leaves without is the end); decodes nothing."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(_PNG_SIGNATURE))
            size = os.fstat(f.fileno()).st_size
            if size < len(_PNG_SIGNATURE) + len(_PNG_END):
                return False
            f.seek(size - len(_PNG_END))
            return head == _PNG_SIGNATURE and f.read() == _PNG_END
    except OSError:
        return False


def whole_count(clip_dir: str | os.PathLike) -> int:
    """Depth frames that survived a crash: contiguous from 0, each a complete PNG."""
    count = depth_count(clip_dir)
    for index in range(count):
        if not _whole_png(frame_path(clip_dir, index)):
            return index
    return count


def trim(clip_dir: str | os.PathLike, keep: int) -> None:
    """Remove every depth file from frame ``keep`` on, and the writer's temporary files."""
    folder = depth_folder(clip_dir)
    try:
        names = os.listdir(folder)
    except FileNotFoundError:
        return
    for name in names:
        match = _NAME.match(name)
        if name.endswith(".tmp") or (match and int(match.group(1)) >= keep):
            os.remove(os.path.join(folder, name))
    fsync_dir(folder)


class DepthWriter:
    """Appends depth frames to ``CLIP/depth/``; ``open_file`` opens each file (tests pass one
    that fills up, as for the video). Files are renamed into place whole, and made durable by
    :meth:`sync`."""

    def __init__(self, clip_dir: str | os.PathLike, *, open_file: Callable = open):
        self.folder = depth_folder(clip_dir)
        os.makedirs(self.folder, exist_ok=True)
        self._open_file = open_file
        self.count = 0
        self._unsynced: list[str] = []

    def add(self, depth: np.ndarray) -> None:
        self.add_encoded(encode_depth(depth))

    def add_encoded(self, png: bytes) -> None:
        final = os.path.join(self.folder, f"{self.count:06d}.png")
        temporary = final + ".tmp"
        try:
            with self._open_file(temporary, "wb") as f:
                f.write(png)
        except BaseException:
            discard(temporary)
            raise
        os.rename(temporary, final)
        self._unsynced.append(final)
        self.count += 1

    def sync(self) -> None:
        """Make every frame written so far durable: each file, then the folder's entries."""
        for path in self._unsynced:
            fd = os.open(path, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        self._unsynced = []
        fsync_dir(self.folder)
