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

import numpy as np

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


_Frames = tuple  # (positions of the frames' data, their sizes): two int64 arrays


class _Damage(Exception):
    """What is structurally wrong with an AVI, as :func:`check` words it."""


def _chunks(file: BinaryIO, start: int, end: int, what: str):
    """(fourcc, list kind or None, position, size) of each chunk from ``start`` to ``end``, in
    order, each kept inside ``end``: a chunk that would run past it is :class:`_Damage`. Fewer
    than 8 bytes left over at the end (padding) are not a chunk."""
    position = start
    while position + 8 <= end:
        file.seek(position)
        fourcc, size = struct.unpack("<4sI", file.read(8))
        kind = None
        if fourcc in (b"LIST", b"RIFF"):
            if size < 4:
                raise _Damage(f"has a garbled {what} at byte {position} (a {fourcc.decode()} "
                              f"of {size} bytes)")
            kind = file.read(4)
        if position + 8 + size > end:
            raise _Damage(f"has a garbled {what} at byte {position} ({_name(kind or fourcc)!r} "
                          f"claims {size} bytes, past the end of its list at byte {end})")
        yield fourcc, kind, position, size
        position += 8 + size + size % 2


def _name(fourcc: bytes) -> str:
    return fourcc.decode("latin-1")


def _known_id(ckid: bytes, streams: int) -> bool:
    """True for what an idx1 entry may name besides the video's frames: another stream's chunk
    (``01wb``), a ``rec `` list, an OpenDML ``ix##`` index or padding."""
    if ckid in (b"rec ", b"JUNK"):
        return True
    if ckid[:2] == b"ix" and ckid[2:].isdigit():
        return True
    return ckid[:2].isdigit() and int(ckid[:2]) < streams and ckid[2:].isalpha() \
        and ckid[2:].islower()


def check(path: str, frames: int) -> str | None:
    """What is structurally wrong with the AVI at ``path`` that should hold ``frames`` frames.

    ``None`` for any well-formed RIFF AVI with a video stream of ``frames`` frames, whoever
    wrote it: :class:`AviWriter` (and so :func:`repair`), OpenCV's ``VideoWriter``, FFmpeg. The
    ordinary chunks other writers add (``JUNK`` padding, ``LIST INFO``, ``LIST odml``, other
    streams, ``ix##`` indexes inside ``movi``, ``RIFF AVIX`` continuations past 1 GiB) are
    skipped. A file is damaged when it is shorter than its RIFF size says (truncated), has bytes
    after its end that are no ``AVIX`` continuation, has a chunk whose size runs past the list
    holding it, has no ``hdrl`` or ``movi`` list or no video stream, or its index (``idx1``, or
    OpenDML's ``indx`` with its ``ix##`` chunks) is garbled, points outside the frames, or counts
    another number of frames; the first, middle and last frame chunks are read where the index
    puts them (and must start a JPEG in an MJPEG stream). Cheap (a few small reads plus the
    index, 16 bytes a frame; a file with neither index has its frame list walked, 8 bytes a
    frame); it decodes nothing, so a frame garbled inside its own chunk passes. Empty frame
    chunks (a writer's dropped frames) decode to nothing and are not counted.
    """
    with open(path, "rb") as file:
        try:
            _check(file, frames)
        except _Damage as damage:
            return str(damage)
    return None


def _check(file: BinaryIO, frames: int) -> None:
    length = os.fstat(file.fileno()).st_size
    head = file.read(12)
    if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"AVI ":
        raise _Damage("is not an AVI file")
    expected = struct.unpack("<I", head[4:8])[0] + 8
    if length < expected:
        raise _Damage(f"is truncated ({length} of {expected} bytes)")
    parts = [(12, expected)]  # (start, end) of the RIFF AVI and each RIFF AVIX after it
    position = expected + (expected % 2 and length > expected)  # the odd RIFF's pad byte
    while position < length:  # OpenDML: a file past 1 GiB goes on in RIFF AVIX chunks
        file.seek(position)
        more = file.read(12)
        if len(more) < 12 or more[:4] != b"RIFF" or more[8:12] != b"AVIX":
            raise _Damage(f"has {length - position} bytes of junk after its end "
                          f"({position} bytes)")
        end = position + 8 + struct.unpack("<I", more[4:8])[0]
        if end > length:
            raise _Damage(f"is truncated ({length} of {end} bytes)")
        parts.append((position + 12, end))
        position = end + end % 2
    top = list(_chunks(file, 12, expected, "chunk table"))
    found = ", ".join(_name(kind or fourcc) for fourcc, kind, _, _ in top)
    lists = {}
    for fourcc, kind, at, size in top:
        name = kind if fourcc == b"LIST" else fourcc
        if name in (b"hdrl", b"movi", b"idx1"):
            if name in lists:
                raise _Damage(f"has a garbled chunk table (found {found!r}: two "
                              f"{_name(name)!r})")
            lists[name] = (at, size)
    for name in (b"hdrl", b"movi"):
        if name not in lists:
            raise _Damage(f"has a garbled chunk table (found {found!r}: no {_name(name)!r} "
                          f"list)")
    movies = [(lists[b"movi"][0] + 12, lists[b"movi"][0] + 8 + lists[b"movi"][1])]
    for start, end in parts[1:]:
        inner = [(at, size) for fourcc, kind, at, size in _chunks(file, start, end, "chunk table")
                 if fourcc == b"LIST" and kind == b"movi"]
        if len(inner) != 1:
            raise _Damage(f"has a garbled continuation (the RIFF AVIX at byte {start - 12} "
                          f"holds {len(inner)} 'movi' lists, not 1)")
        movies.append((inner[0][0] + 12, inner[0][0] + 8 + inner[0][1]))

    stream, streams, mjpeg, indx = _video_stream(file, *lists[b"hdrl"])
    ids = (b"%02ddc" % stream, b"%02ddb" % stream)
    if b"idx1" in lists and len(parts) == 1:
        chunks = _idx1_frames(file, lists[b"idx1"], movies[0], ids, streams, frames)
    elif indx is not None:
        chunks = _odml_frames(file, indx, ids, length, frames)
    else:
        chunks = _walked_frames(file, movies, ids)
    at, size = chunks
    if len(at) != frames:
        raise _Damage(f"has {len(at)} frames, not the {frames} of its clip")
    inside = np.zeros(len(at), bool)
    for start, end in movies:
        inside |= (at - 8 >= start) & (at + size <= end)
    if not inside.all():
        raise _Damage(f"has an index that points outside its frames (frame "
                      f"{int(np.argmin(inside))} of {frames})")
    for n in sorted({0, frames // 2, frames - 1}):
        file.seek(int(at[n]) - 8)
        chunk = file.read(10)
        if chunk[:4] not in ids or chunk[4:8] != struct.pack("<I", int(size[n])) \
                or (mjpeg and chunk[8:] != b"\xff\xd8"):
            raise _Damage(f"has garbage where frame {n} should be")


def _video_stream(file: BinaryIO, at: int, size: int) -> tuple[int, int, bool, tuple | None]:
    """(the first video stream's number, the number of streams, whether it is MJPEG, where its
    OpenDML super index is as (position, size) or None) from the ``hdrl`` list at ``at``."""
    strls = [(position, length) for fourcc, kind, position, length
             in _chunks(file, at + 12, at + 8 + size, "header")
             if fourcc == b"LIST" and kind == b"strl"]
    for n, (position, length) in enumerate(strls):
        parts = {}
        for fourcc, _, inner, inner_size in _chunks(file, position + 12, position + 8 + length,
                                                    "header"):
            parts.setdefault(fourcc, (inner, inner_size))
        if b"strh" not in parts:
            raise _Damage(f"has a garbled header (stream {n} has no 'strh')")
        file.seek(parts[b"strh"][0] + 8)
        strh = file.read(8)
        if strh[:4] != b"vids":
            continue
        compression = b""
        if b"strf" in parts and parts[b"strf"][1] >= 20:
            file.seek(parts[b"strf"][0] + 8 + 16)
            compression = file.read(4)
        mjpeg = b"MJPG" in (strh[4:8].upper(), compression.upper())
        return n, len(strls), mjpeg, parts.get(b"indx")
    raise _Damage(f"has no video stream in its header ({len(strls)} streams)")


def _idx1_frames(file: BinaryIO, idx1: tuple[int, int], movi: tuple[int, int],
                 ids: tuple[bytes, bytes], streams: int, frames: int) -> _Frames:
    """The non-empty frames the ``idx1`` index lists."""
    at, size = idx1
    if size % 16:
        raise _Damage(f"has a garbled index ({size} bytes, not a whole number of entries)")
    file.seek(at + 8)
    entries = np.frombuffer(file.read(size), dtype=[("id", "V4"), ("flags", "<u4"),
                                                    ("offset", "<u4"), ("size", "<u4")])
    ckid = entries["id"]
    video = (ckid == np.void(ids[0])) | (ckid == np.void(ids[1]))
    for other in np.unique(ckid[~video]):
        if not _known_id(other.tobytes(), streams):
            n = int(np.argmax(ckid == other))
            raise _Damage(f"has a garbled index (entry {n} of {len(entries)})")
    listed = entries[video & (entries["size"] > 0)]
    if len(listed) != frames:
        raise _Damage(f"has an index of {len(listed)} frames, not the {frames} of its clip")
    offset, length = listed["offset"].astype(np.int64), listed["size"].astype(np.int64)
    # Offsets count from the 'movi' fourcc; a few old writers made them absolute.
    base = movi[0] - 4
    if not _frame_header_at(file, base + int(offset[0]), ids, int(length[0])):
        if not _frame_header_at(file, int(offset[0]), ids, int(length[0])):
            raise _Damage("has garbage where frame 0 should be")
        base = 0
    return base + offset + 8, length


def _frame_header_at(file: BinaryIO, position: int, ids: tuple[bytes, bytes], size: int) -> bool:
    file.seek(position)
    return file.read(8) in (ids[0] + struct.pack("<I", size), ids[1] + struct.pack("<I", size))


def _odml_frames(file: BinaryIO, indx: tuple[int, int], ids: tuple[bytes, bytes], length: int,
                 frames: int) -> _Frames:
    """The non-empty frames OpenDML's super index ``indx`` lists through its ``ix##``
    chunks."""
    at, size = indx
    file.seek(at + 8)
    head = file.read(24)
    longs, _, kind, count = struct.unpack("<HBBI", head[:8]) if len(head) == 24 else (0, 0, 1, 0)
    if longs != 4 or kind != 0 or 24 + 16 * count > size:
        raise _Damage(f"has a garbled OpenDML index (the 'indx' at byte {at})")
    positions, sizes = [], []
    for offset, _, _ in struct.iter_unpack("<QII", file.read(16 * count)):
        file.seek(offset)
        ix = file.read(32)
        if len(ix) < 32 or ix[:2] != b"ix":
            raise _Damage(f"has a garbled OpenDML index (no 'ix' chunk at byte {offset})")
        ix_size, longs, _, kind, entries, _, base = struct.unpack("<IHBBI4sQ", ix[4:28])
        if longs != 2 or kind != 1 or 24 + 8 * entries > ix_size or offset + 8 + ix_size > length:
            raise _Damage(f"has a garbled OpenDML index (the 'ix' chunk at byte {offset})")
        file.seek(offset + 32)
        pairs = np.frombuffer(file.read(8 * entries), "<u4").reshape(-1, 2).astype(np.int64)
        chunk_sizes = pairs[:, 1] & 0x7FFFFFFF  # the top bit marks a delta frame
        positions.append(base + pairs[chunk_sizes > 0, 0])
        sizes.append(chunk_sizes[chunk_sizes > 0])
    at = np.concatenate(positions) if positions else np.zeros(0, np.int64)
    size = np.concatenate(sizes) if sizes else np.zeros(0, np.int64)
    if len(at) != frames:
        raise _Damage(f"has an index of {len(at)} frames, not the {frames} of its clip")
    return at, size


def _walked_frames(file: BinaryIO, movies: list[tuple[int, int]],
                   ids: tuple[bytes, bytes]) -> _Frames:
    """The non-empty frame chunks in the ``movi`` lists (and the ``rec `` lists inside them),
    in file order, for a file with no index: every chunk header is read."""
    found = _walked(file, movies, ids)
    return (np.array([at for at, _ in found], np.int64),
            np.array([size for _, size in found], np.int64))


def _walked(file: BinaryIO, movies: list[tuple[int, int]],
            ids: tuple[bytes, bytes]) -> list[tuple[int, int]]:
    found = []
    for start, end in movies:
        for fourcc, kind, at, size in _chunks(file, start, end, "frame list"):
            if fourcc == b"LIST" and kind == b"rec ":
                found += _walked(file, [(at + 12, at + 8 + size)], ids)
            elif fourcc in ids and size:
                found.append((at + 8, size))
    return found
