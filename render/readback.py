"""Reading the picture back from GL without stalling the frame: a ring of pixel-buffer objects.

``framebuffer.read()`` into client memory waits until the GPU has finished the frame and copied
it out: on a discrete GPU a few milliseconds of the frame's budget spent idle. Read into a
pixel-buffer object instead, the copy is queued like a draw call and the call returns at once;
the data is mapped ``delay`` frames later, when the GPU finished it long ago. The price is that
many frames of latency (one by default: 33 ms at 30 fps). moderngl has no fences, so the ring
is a fixed depth rather than polled. On llvmpipe (this machine's GL) the copy runs on the CPU
either way; the ring costs nothing there and saves the stall where there is a GPU.
"""
from __future__ import annotations

from collections import deque

import moderngl
import numpy as np

from .context import check_gl


class PboRing:
    """Readbacks of a framebuffer's RGBA8 pixels (``size`` w x h, row 0 first), handed out
    ``delay`` pushes after they were issued."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], delay: int = 1):
        if delay < 1:
            raise ValueError(f"delay must be at least 1 frame, not {delay}")
        self.size = (int(size[0]), int(size[1]))
        self.nbytes = self.size[0] * self.size[1] * 4
        self._buffers = [ctx.buffer(reserve=self.nbytes) for _ in range(delay + 1)]
        check_gl(ctx, f"{delay + 1} pixel buffers of {self.nbytes} bytes")
        self._issued: deque[moderngl.Buffer] = deque()
        self._free = deque(self._buffers)
        self.delay = delay

    def push(self, source: moderngl.Framebuffer | moderngl.Texture,
             out: np.ndarray | None) -> bool:
        """Queue the readback of ``source`` (a framebuffer, or an RGBA8 texture of ``size``)
        and, once ``delay`` frames are in flight, copy the oldest into ``out`` (uint8,
        ``nbytes``): True when ``out`` was filled. With ``out`` None nothing is handed out and
        the oldest readback is dropped."""
        buffer = self._free.popleft()
        if isinstance(source, moderngl.Texture):
            source.read_into(buffer)
        else:
            source.read_into(buffer, viewport=(0, 0, *self.size), components=4)
        self._issued.append(buffer)
        if len(self._issued) <= self.delay:
            return False
        oldest = self._issued.popleft()
        if out is not None:
            oldest.read_into(out)
        self._free.append(oldest)
        return out is not None

    def release(self) -> None:
        for buffer in self._buffers:
            buffer.release()
        self._buffers.clear()
        self._issued.clear()
        self._free.clear()
