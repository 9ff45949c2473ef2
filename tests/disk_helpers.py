"""A disk that fills on demand, as a fixture (``disk``), and a clip decoded frame by frame:
shared by the recording, depth and runtime disk-full tests (registered in conftest.py)."""
from __future__ import annotations

import builtins
import errno
import os

import cv2
import pytest

import capture.avi
import capture.durable
import capture.partial


class Disk:
    """``open()`` for the store's files: once ``full`` every write raises ENOSPC, as a real full
    disk does, whichever of the recorder, the AVI repair or the JSON writer is writing. With
    ``room`` (bytes) set, writes take what is left of it, the part that fits is written, and
    ENOSPC comes once it is spent: a disk filling in the middle of a write."""

    def __init__(self):
        self.full = False
        self.room: int | None = None

    def open(self, path, mode="r", *args, **kwargs):
        real = builtins.open(path, mode, *args, **kwargs)
        if mode.startswith("r") and "+" not in mode:
            return real
        disk = self

        class File:
            def __getattr__(self, name):
                return getattr(real, name)

            def write(self, data):
                if disk.room is not None and len(data) > disk.room:
                    real.write(data[:disk.room])
                    disk.room, disk.full = 0, True
                if disk.full:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), path)
                if disk.room is not None:
                    disk.room -= len(data)
                return real.write(data)

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                real.close()
        return File()


@pytest.fixture
def disk(monkeypatch):
    disk = Disk()
    for module in (capture.avi, capture.durable, capture.partial):
        monkeypatch.setattr(module, "open", disk.open, raising=False)
    return disk


def decoded(path):
    cap = cv2.VideoCapture(str(path))
    images = []
    while (image := cap.read()[1]) is not None:
        images.append(image)
    return images
