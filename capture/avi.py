"""MJPEG in AVI, written by us so that a recording survives a crash.

OpenCV's ``VideoWriter`` keeps the whole stream in memory until ``release()``: a process killed
after a minute leaves an empty file. Here each JPEG is appended as one ``00dc`` chunk, the caller
syncs the file every second, and ``close()`` appends the ``idx1`` index and patches the sizes in the
fixed-length header. :func:`repair` finishes a file whose writer died: it keeps the complete JPEG
chunks (no re-encoding) and writes the index and header a clean close would have written.
OpenCV, FFmpeg and every player read the result; every frame is a key frame.
"""
from __future__ import annotations

import os
import struct
from typing import BinaryIO

_AVIF_HASINDEX = 0x10
_AVIIF_KEYFRAME = 0x10
_FRAME_ID = b"00dc"


def _chunk(fourcc: bytes, data: bytes) -> bytes:
    return fourcc + struct.pack("<I", len(data)) + data + (b"\0" if len(data) % 2 else b"")


def _list(kind: bytes, payload: bytes) -> bytes:
    return b"LIST" + struct.pack("<I", 4 + len(payload)) + kind + payload


def _header(width: int, height: int, fps: float, frames: int, largest: int,
            movi_size: int, riff_size: int) -> bytes:
    rate, scale = round(fps * 1000), 1000
    avih = struct.pack("<10I16x", round(1e6 / fps), largest * max(1, round(fps)), 0,
                       _AVIF_HASINDEX, frames, 0, 1, largest, width, height)
    strh = b"vids" + b"MJPG" + struct.pack("<IHHIIIIIIIIhhhh", 0, 0, 0, 0, scale, rate, 0,
                                           frames, largest, 0xFFFFFFFF, 0, 0, 0, width, height)
    strf = struct.pack("<IiiHH4sIiiII", 40, width, height, 1, 24, b"MJPG",
                       width * height * 3, 0, 0, 0, 0)
    hdrl = _list(b"hdrl", _chunk(b"avih", avih)
                 + _list(b"strl", _chunk(b"strh", strh) + _chunk(b"strf", strf)))
    return (b"RIFF" + struct.pack("<I", riff_size) + b"AVI " + hdrl
            + b"LIST" + struct.pack("<I", movi_size) + b"movi")


class AviWriter:
    """Appends JPEG frames to an open binary file; ``index`` holds (offset, size) per frame."""

    def __init__(self, file: BinaryIO, width: int, height: int, fps: float,
                 index: list[tuple[int, int]] | None = None):
        self._file = file
        self.width, self.height, self.fps = width, height, fps
        self._header_size = len(_header(width, height, fps, 0, 0, 0, 0))
        self._movi = self._header_size - 4  # idx1 offsets count from the 'movi' fourcc
        if index is None:
            file.write(_header(width, height, fps, 0, 0, 0, 0))
            index = []
        self.index = index

    @property
    def frames(self) -> int:
        return len(self.index)

    def add(self, jpeg: bytes) -> None:
        offset = self._file.tell() - self._movi
        self._file.write(_chunk(_FRAME_ID, jpeg))
        self.index.append((offset, len(jpeg)))

    def sync(self) -> None:
        """Make every frame added so far durable."""
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Append the index, patch the header, sync. The file stays open (the caller owns it)."""
        end = self._file.tell()
        entries = b"".join(struct.pack("<4sIII", _FRAME_ID, _AVIIF_KEYFRAME, offset, size)
                           for offset, size in self.index)
        self._file.write(_chunk(b"idx1", entries))
        riff_size = self._file.tell() - 8
        largest = max((size for _, size in self.index), default=0)
        self._file.seek(0)
        self._file.write(_header(self.width, self.height, self.fps, self.frames, largest,
                                 end - self._movi, riff_size))
        self._file.seek(0, os.SEEK_END)
        self.sync()


def complete_frames(file: BinaryIO, header_size: int, limit: int) -> list[tuple[int, int]]:
    """(offset, size) of up to ``limit`` whole JPEG chunks after a header of ``header_size``."""
    file.seek(0, os.SEEK_END)
    length = file.tell()
    position, index, movi = header_size, [], header_size - 4
    while len(index) < limit and position + 8 <= length:
        file.seek(position)
        fourcc, size = struct.unpack("<4sI", file.read(8))
        if fourcc != _FRAME_ID or position + 8 + size > length:
            break
        data = file.read(size)
        if not (data.startswith(b"\xff\xd8") and data.rstrip(b"\0").endswith(b"\xff\xd9")):
            break
        index.append((position - movi, size))
        position += 8 + size + size % 2
    return index


def repair(path: str, width: int, height: int, fps: float, limit: int) -> int:
    """Finish the AVI at ``path`` written by a dead :class:`AviWriter`; return frames kept."""
    header_size = len(_header(width, height, fps, 0, 0, 0, 0))
    with open(path, "r+b") as file:
        index = complete_frames(file, header_size, limit)
        if index:
            offset, size = index[-1]
            file.truncate(header_size - 4 + offset + 8 + size + size % 2)
            file.seek(0, os.SEEK_END)
            AviWriter(file, width, height, fps, index).close()
    return len(index)
