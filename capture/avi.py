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


def read_header(path: str) -> tuple[int, int, float] | None:
    """(width, height, fps) from the header an :class:`AviWriter` wrote at ``path``, or None.

    What a recording is can be read back from its video alone, so a lost or garbled plan file
    beside it does not lose the frames.
    """
    with open(path, "rb") as file:
        head = file.read(136)
    if (len(head) < 136 or head[:4] != b"RIFF" or head[8:12] != b"AVI "
            or head[24:28] != b"avih" or head[100:104] != b"strh" or head[108:116] != b"vidsMJPG"):
        return None
    width, height = struct.unpack("<2I", head[64:72])
    scale, rate = struct.unpack("<2I", head[128:136])
    if not (width and height and scale and rate):
        return None
    return width, height, rate / scale


def complete_frames(file: BinaryIO, header_size: int, limit: float) -> list[tuple[int, int]]:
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


def repair(path: str, width: int, height: int, fps: float, limit: float) -> int:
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


def check(path: str, frames: int) -> str | None:
    """What is structurally wrong with the AVI at ``path`` that should hold ``frames`` frames.

    ``None`` when it has the layout :class:`AviWriter` (and so :func:`repair`) leaves: a RIFF size
    that matches the file's length, ``hdrl`` then ``movi`` then an ``idx1`` listing ``frames``
    key frames that tile ``movi`` exactly, and the first, middle and last frame chunks where the
    index puts them, each starting a JPEG. Cheap (a few small reads plus the index, 16 bytes a
    frame); it decodes nothing, so a JPEG garbled inside its own chunk passes.
    """
    with open(path, "rb") as file:
        length = os.fstat(file.fileno()).st_size
        head = file.read(12)
        if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"AVI ":
            return "is not an AVI file"
        expected = struct.unpack("<I", head[4:8])[0] + 8
        if length < expected:
            return f"is truncated ({length} of {expected} bytes)"
        if length > expected:
            return f"has {length - expected} bytes of junk after its end ({expected} bytes)"
        chunks, position = {}, 12
        while position + 8 <= length:  # top-level chunks: LIST hdrl, LIST movi, idx1
            file.seek(position)
            fourcc, size = struct.unpack("<4sI", file.read(8))
            if fourcc == b"LIST":
                fourcc = file.read(4)
            if fourcc in chunks or position + 8 + size > length:
                return f"has a garbled chunk table at byte {position}"
            chunks[fourcc] = (position, size)
            position += 8 + size + size % 2
        if list(chunks) != [b"hdrl", b"movi", b"idx1"]:
            return f"has a garbled chunk table (found {b', '.join(chunks).decode('latin-1')!r})"
        movi_at, movi_size = chunks[b"movi"]
        idx_at, idx_size = chunks[b"idx1"]
        if idx_size != 16 * frames:
            return f"has an index of {idx_size / 16:g} frames, not the {frames} of its clip"
        file.seek(idx_at + 8)
        entries = list(struct.iter_unpack("<4sIII", file.read(idx_size)))
        offset = 4  # offsets count from the 'movi' fourcc
        for n, (fourcc, flags, at, size) in enumerate(entries):
            if fourcc != _FRAME_ID or not flags & _AVIIF_KEYFRAME or at != offset:
                return f"has a garbled index (entry {n} of {frames})"
            offset += 8 + size + size % 2
        if offset != movi_size:
            return f"has an index that does not match its frames ({offset} of {movi_size} bytes)"
        for n in sorted({0, frames // 2, frames - 1}):
            _, _, at, size = entries[n]
            file.seek(movi_at + 8 + at)
            chunk = file.read(10)
            if chunk[:8] != _FRAME_ID + struct.pack("<I", size) or chunk[8:] != b"\xff\xd8":
                return f"has garbage where frame {n} should be"
    return None
