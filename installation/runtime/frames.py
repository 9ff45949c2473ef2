"""Where a playing clip's pixels come from, without holding whole clips in memory.

A library clip is MJPEG (every frame a key frame), so any frame can be decoded on demand; a
small LRU of decoded frames covers the few frames a crossfade or loop revisits. A clip still
being recorded keeps its frames as JPEG bytes in memory (about 30 MB for 10 s of 720p) until
the recording is finished and the file takes over. The renderer's GPU cache sits in front of
both, so each frame is decoded about once per pass through the loop.
"""
from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Mapping

import cv2
import numpy as np

from capture import ClipError


class FrameStore(ABC):
    """Random access to a clip's frames as BGR uint8 at ``size`` (w, h)."""

    def __init__(self, size: tuple[int, int]):
        self.size = (int(size[0]), int(size[1]))

    @abstractmethod
    def __len__(self) -> int: ...

    @abstractmethod
    def get(self, index: int) -> np.ndarray: ...

    def close(self) -> None:  # noqa: B027 (a no-op default on purpose, not abstract)
        """Release what the store holds open (a file handle); safe to call twice. The default
        does nothing, so a store that holds nothing open need not override it."""

    def _fit(self, img: np.ndarray) -> np.ndarray:
        if (img.shape[1], img.shape[0]) != self.size:
            img = cv2.resize(img, self.size, interpolation=cv2.INTER_AREA)
        return img


class LiveFrames(FrameStore):
    """Frames of a recording in progress, kept JPEG-compressed in memory."""

    def __init__(self, size: tuple[int, int], quality: int = 90):
        super().__init__(size)
        self._jpegs: list[bytes] = []
        self._lock = threading.Lock()
        self._params = [cv2.IMWRITE_JPEG_QUALITY, quality]

    def append(self, image: np.ndarray) -> int:
        ok, buf = cv2.imencode(".jpg", self._fit(image), self._params)
        if not ok:
            raise ValueError("a camera frame could not be JPEG-encoded")
        with self._lock:
            self._jpegs.append(buf.tobytes())
            return len(self._jpegs) - 1

    def __len__(self) -> int:
        with self._lock:
            return len(self._jpegs)

    def get(self, index: int) -> np.ndarray:
        with self._lock:
            data = self._jpegs[index]
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)


class FileFrames(FrameStore):
    """Frames decoded from an intra-only clip file by seeking, with an LRU of decoded frames.

    :meth:`close` releases the file handle; a read after it opens the file again, because the
    catalog may close a clip that leaves the rotation while the screen still fades it out."""

    def __init__(self, path: str, size: tuple[int, int] | None = None, frames: int | None = None,
                 cache: int = 16):
        cap = _open_video(path)
        native = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        super().__init__(size or native)
        self.path = path
        self._cap = cap
        self._count = int(frames if frames is not None else cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self._next = 0  # the frame a plain read() returns next
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._capacity = cache
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return self._count

    def get(self, index: int) -> np.ndarray:
        if not 0 <= index < self._count:
            raise IndexError(f"frame {index} of a {self._count}-frame clip")
        with self._lock:
            hit = self._cache.get(index)
            if hit is not None:
                self._cache.move_to_end(index)
                return hit
            if self._cap is None:
                self._cap, self._next = _open_video(self.path), 0
            if index != self._next:
                self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)
            ok, img = self._cap.read()
            if not ok or img is None:
                raise ClipError(f"{self.path}: frame {index} does not decode")
            self._next = index + 1
            img = self._fit(img)
            self._cache[index] = img
            if len(self._cache) > self._capacity:
                self._cache.popitem(last=False)
            return img

    def close(self) -> None:
        with self._lock:
            if self._cap is not None:
                self._cap.release()
                self._cap = None


def _open_video(path: str) -> cv2.VideoCapture:
    cap = cv2.VideoCapture(path)
    if not cap.isOpened():
        raise ClipError(f"{path}: cannot be opened as video (removed from the library?)")
    return cap


class StillFrames(FrameStore):
    """One picture (what the screen shows while the gallery is closed)."""

    def __init__(self, image: np.ndarray, size: tuple[int, int]):
        super().__init__(size)
        self._image = self._fit(image)

    def __len__(self) -> int:
        return 1

    def get(self, index: int) -> np.ndarray:
        return self._image


class FrameStores(Mapping):
    """The frame stores the renderer may draw from, by clip id: the one owner of that map.

    The gallery puts a clip's store in when the clip comes on screen and keeps only what is on
    screen (and the clip it fades from); the renderer's frames, the portrait and its matte part
    read through it, from their own threads (iteration takes a snapshot)."""

    def __init__(self):
        self._stores: dict[str, FrameStore] = {}
        self._lock = threading.Lock()

    def __getitem__(self, clip_id: str) -> FrameStore:
        return self._stores[clip_id]

    def __iter__(self):
        with self._lock:
            return iter(list(self._stores))

    def __len__(self) -> int:
        return len(self._stores)

    def put(self, clip_id: str, store: FrameStore) -> None:
        with self._lock:
            self._stores[clip_id] = store

    def frame(self, clip_id: str, index: int) -> np.ndarray:
        """The renderer's frame provider: frame ``index`` of clip ``clip_id``."""
        return self._stores[clip_id].get(index)

    def keep_only(self, keep: set[str]) -> None:
        """Forget every store but those of ``keep`` (left open: a library clip's store is the
        catalog's too, and closed with the gallery)."""
        with self._lock:
            for cid in [c for c in self._stores if c not in keep]:
                del self._stores[cid]

    def close(self) -> None:
        """Close every store and forget them (the gallery's end)."""
        with self._lock:
            stores, self._stores = list(self._stores.values()), {}
        for store in stores:
            store.close()
