"""The picture as an NDI source on the LAN, for Resolume, TouchDesigner or OBS to take live.

The binding is cyndilib (MIT), whose wheel bundles the NDI runtime (libndi, under the NDI SDK
licence: free to use and redistribute, not open source; see docs/show-control.md). It is
imported only when an NDI output is asked for, so a machine without it runs every other output.

Nothing of the send may slow the show. Each frame the picture's readback is queued through a
:class:`~render.readback.PboRing`: straight from its ``output_texture`` where it has one of
this output's size (the renderer, the portrait), else (the pond, another size) after
presenting it into this output's own target (``present(framebuffer, flip)``, letterboxed; on
llvmpipe that draw and the readback behind it cost 40 ms at 1280x720, against 1.5 for the
direct read). The frame read back a frame later goes to a sending thread through a one-frame
mailbox, where a newer frame
replaces one not yet sent (counted in ``skipped``). The thread calls the binding's asynchronous
send (which copies the frame and returns). So a stalled network costs the show the copy into
the mailbox, never a wait: the receiver gets the newest frame when the network lets it.
"""
from __future__ import annotations

import logging
import threading
from collections import deque
from fractions import Fraction
from typing import Callable, Protocol

import moderngl
import numpy as np

from .context import GLContext, check_gl
from .errors import RenderError
from .outputs import Output
from .readback import PboRing

log = logging.getLogger(__name__)


class NdiUnavailable(RenderError):
    """The NDI binding or its runtime cannot run here; the show goes on without the source."""


class FrameSender(Protocol):
    """What the sending thread needs of a binding: one RGBX frame (uint8, flat) at a time."""

    def send(self, frame: np.ndarray) -> None: ...

    def close(self) -> None: ...


class CyndiSender:
    """An NDI source named ``name`` sending RGBX frames of ``size`` at ``fps`` through cyndilib.

    ``clock_video`` is off: the show paces itself, and a clocked send would block the thread."""

    def __init__(self, name: str, size: tuple[int, int], fps: float):
        try:
            from cyndilib.sender import Sender
            from cyndilib.video_frame import VideoSendFrame
            from cyndilib.wrapper.ndi_structs import FourCC
        except (ImportError, OSError) as exc:  # not installed, or libndi will not load
            raise NdiUnavailable(f"the NDI binding cannot load ({exc}); install it with `pip "
                                 "install cyndilib` (its wheel carries the NDI runtime)") from None
        try:
            frame = VideoSendFrame()
            frame.set_resolution(*size)
            frame.set_fourcc(FourCC.RGBX)
            frame.set_frame_rate(Fraction(fps).limit_denominator(1001))
            self._sender = Sender(name, clock_video=False)
            self._sender.set_video_frame(frame)
            self._sender.open()
        except Exception as exc:  # noqa: BLE001 - whatever the runtime says, it is one line
            raise NdiUnavailable(f"the NDI runtime would not open a source ({exc})") from None
        self.name = self._sender.name  # "HOST (name)": what receivers list

    def send(self, frame: np.ndarray) -> None:
        self._sender.write_video_async(frame)

    def connections(self) -> int:
        return self._sender.get_num_connections(0.0)

    def close(self) -> None:
        self._sender.close()


class _SendThread:
    """Hands the newest frame to ``sender.send`` on its own thread; ``recycle`` takes each
    array back once the binding is done with it (the binding copies during ``send``)."""

    def __init__(self, sender: FrameSender, recycle: Callable[[np.ndarray], None]):
        self.sender, self._recycle = sender, recycle
        self._cond = threading.Condition()
        self._slot: np.ndarray | None = None
        self._stopping = False
        self.skipped = self.sent = 0
        self.failure: str | None = None
        self._thread = threading.Thread(target=self._run, name="ndi-send", daemon=True)
        self._thread.start()

    def offer(self, frame: np.ndarray) -> None:
        with self._cond:
            if self._slot is not None:  # the network is behind: the older frame is not sent
                self._recycle(self._slot)
                self.skipped += 1
            self._slot = frame
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._slot is not None or self._stopping)
                if self._stopping:
                    return
                frame, self._slot = self._slot, None
            try:
                self.sender.send(frame)
                self.sent += 1
            except Exception as exc:  # noqa: BLE001 - the source stops, the show does not
                self.failure = f"the NDI send failed ({exc}); the source stopped"
                log.warning(self.failure, extra={"part": "ndi"})
                return
            finally:
                self._recycle(frame)

    def close(self) -> None:
        with self._cond:
            self._stopping = True
            self._cond.notify()
        self._thread.join(timeout=5)


class NdiOutput(Output):
    """Sends each written picture as the NDI source ``name``, at ``size`` (letterboxed into
    it), without waiting on the network. ``sender`` replaces the binding (a test's or a
    benchmark's); ``delay`` is the readback ring's depth in frames."""

    def __init__(self, context: GLContext | moderngl.Context, size: tuple[int, int], fps: float,
                 name: str = "video-texture", delay: int = 1, sender: FrameSender | None = None):
        self.ctx: moderngl.Context = getattr(context, "ctx", context)
        self.size = (int(size[0]), int(size[1]))
        self.frames = 0
        self._sender = sender or CyndiSender(name, self.size, fps)
        self._texture = self.ctx.texture(self.size, 4)
        self._fbo = self.ctx.framebuffer(color_attachments=[self._texture])
        check_gl(self.ctx, f"a {self.size[0]}x{self.size[1]} NDI target")
        self._ring = PboRing(self.ctx, self.size, delay)
        # one array filling, one in the mailbox, one in the binding's hands
        self._arrays = deque(np.empty(self._ring.nbytes, np.uint8) for _ in range(3))
        self._starved = 0  # frames with no free array to read into (all in flight)
        self._thread = _SendThread(self._sender, self._arrays.append)

    @property
    def name(self) -> str:
        """The source's name as receivers list it."""
        return getattr(self._sender, "name", "")

    @property
    def sent(self) -> int:
        return self._thread.sent

    def receivers(self) -> int | None:
        """How many receivers take the source now (None: the binding cannot say)."""
        count = getattr(self._sender, "connections", None)
        return count() if count is not None else None

    @property
    def skipped(self) -> int:
        """Frames read back but replaced by a newer one before the network took them."""
        return self._thread.skipped + self._starved

    @property
    def failure(self) -> str | None:
        """Why the source stopped, if it did (the show goes on)."""
        return self._thread.failure

    def write(self, frame) -> None:
        """``frame``: a picture with ``present(framebuffer, flip)`` (a Renderer)."""
        if not callable(getattr(frame, "present", None)):
            raise TypeError("NdiOutput sends a renderer's output; pass the renderer")
        source = getattr(frame, "output_texture", None)
        if (source is None or tuple(source.size) != self.size or source.components != 4
                or source.dtype != "f1"):
            # another size (or no texture to read): letterboxed into this output's target.
            # Row 0 is the picture's top row either way, as NDI wants it. The framebuffer
            # bound before is bound again: released while bound, this one would leave GL
            # pointing at a deleted framebuffer
            bound = self.ctx.fbo
            frame.present(self._fbo, flip=False)
            bound.use()
            source = self._fbo
        out = self._arrays.popleft() if self._arrays else None
        if out is None:
            self._starved += 1
        if self._ring.push(source, out):
            self._thread.offer(out)
        elif out is not None:
            self._arrays.append(out)
        self.frames += 1

    def close(self) -> None:
        if self._ring is None:
            return
        self._thread.close()
        self._sender.close()
        self._ring.release()
        self._fbo.release()
        self._texture.release()
        self._ring = None
