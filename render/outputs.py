"""Where rendered frames go: a video file, PNG frames, or a window paced at the clip's fps.

Every output has ``write(frame)``, ``close()`` and a ``dropped`` counter, and works as a context
manager. ``frame`` is a :class:`~render.renderer.Renderer` (its last drawn output) or, for the
file outputs, a BGR uint8 array. The window output never reads back: it draws the renderer's
output texture straight to the screen.
"""
from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from .context import GLContext
from .errors import RenderError, RenderInputError
from .pacing import FramePacer
from .renderer import Renderer

FOURCC_BY_SUFFIX = {".avi": "MJPG", ".mp4": "mp4v", ".mkv": "FFV1"}


class OutputError(RenderError, OSError):
    """An output could not be written (a full disk, a path that takes no data); what it had
    written is removed, never left looking like a whole file."""


class Output:
    """The common interface. ``dropped`` counts frames that never reached the viewer."""

    dropped = 0

    def write(self, frame: Renderer | np.ndarray) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Finish the output; safe to call twice."""

    def shown(self, frame: Renderer | np.ndarray):
        """What the viewer saw of ``frame`` once :meth:`write` took it: ``frame`` itself here;
        an output that passes it through one more pass (the soft edges) returns that pass's
        picture, so a preview of the output shows what the projector shows."""
        return frame

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _image(frame: Renderer | np.ndarray, size: tuple[int, int] | None = None) -> np.ndarray:
    """The BGR picture of ``frame``, checked against ``size`` (w, h) when one is given."""
    image = frame if isinstance(frame, np.ndarray) else frame.read()
    size = size or image.shape[1::-1]
    if image.shape != (size[1], size[0], 3) or image.dtype != np.uint8:
        raise ValueError(f"frame is {image.dtype} {image.shape}; this output takes uint8 "
                         f"({size[1]}, {size[0]}, 3)")
    return image


def _make_folder(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot make the folder {folder} ({exc.strerror or exc}); give a "
                          "writable path") from None


class VideoFileOutput(Output):
    """A video file through ``cv2.VideoWriter``; the codec follows the suffix.

    ``.avi`` -> MJPG, ``.mp4`` -> mp4v, ``.mkv`` -> FFV1 (lossless) unless ``fourcc`` is given.
    The OpenCV build here has no H.264 encoder. A frame of the wrong size raises (VideoWriter
    would drop it silently). VideoWriter reports a failed write only by its return value and a
    failed trailer or last buffer not at all, so each write is checked and ``close()`` reads
    the finished file back: its frame count, and its last frame (one seek and one decode; a
    header patched after the data was cut off still promises every frame). A shortfall raises
    :class:`OutputError` and removes the file, as does leaving the ``with`` block on an
    exception.
    """

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int],
                 fourcc: str | None = None):
        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        fourcc = fourcc or FOURCC_BY_SUFFIX.get(self.path.suffix.lower())
        if fourcc is None:
            raise RenderInputError(f"no codec for {self.path.suffix!r}; use one of "
                                   f"{sorted(FOURCC_BY_SUFFIX)} or pass fourcc")
        _make_folder(self.path.parent)
        self._writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*fourcc),
                                       float(fps), self.size)
        if not self._writer.isOpened():
            raise OutputError(f"cannot write {fourcc} video to {self.path}")
        self.frames = 0

    def write(self, frame: Renderer | np.ndarray) -> None:
        if self._writer.write(_image(frame, self.size)) is False:
            self._fail(f"writing frame {self.frames + 1} failed")
        self.frames += 1

    def close(self) -> None:
        if self._writer is None:
            return
        self._writer.release()
        self._writer = None
        cap = cv2.VideoCapture(str(self.path))
        try:
            found = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
            last = found == self.frames > 0 and cap.set(cv2.CAP_PROP_POS_FRAMES,
                                                        self.frames - 1) and cap.grab()
        finally:
            cap.release()
        if found != self.frames:
            self._fail(f"it holds {max(found, 0)} of the {self.frames} frames written")
        if self.frames and not last:
            self._fail(f"its last frame ({self.frames}) does not decode")

    def abort(self) -> None:
        """Stop and remove the file: what a failed or interrupted run leaves is not a video."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        self.path.unlink(missing_ok=True)

    def _fail(self, what: str) -> None:
        self.abort()
        raise OutputError(f"{self.path}: {what} (disk full, or a path that takes no data?); "
                          "removed the partial file; free some space or write elsewhere")

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.close()
        else:
            self.abort()


class PngOutput(Output):
    """Numbered PNG files in ``folder``: frame_000000.png, frame_000001.png, ..."""

    def __init__(self, folder: str | Path, pattern: str = "frame_{:06d}.png"):
        self.folder = Path(folder)
        _make_folder(self.folder)
        self.pattern = pattern
        self.frames = 0

    def write(self, frame: Renderer | np.ndarray) -> None:
        path = self.folder / self.pattern.format(self.frames)
        if not cv2.imwrite(str(path), _image(frame)):
            raise OutputError(f"cannot write {path} (disk full, or a folder that takes no "
                              "files?)")
        self.frames += 1


class WindowOutput(Output):
    """Presents a renderer's frames in a window context at ``fps``, on an absolute schedule.

    Frame k is shown at t0 + k / fps (t0: the first write) whatever the display's refresh rate:
    with vsync the pacer wakes half a refresh early, so the swap lands on the refresh nearest
    the frame's time (a 25 fps clip on a 60 Hz display shows frames for 2 or 3 refreshes, and
    never drifts). A frame too late for its slot takes the next one and the missed slots count
    in ``dropped``; ``pacer.frame`` is the slot the next frame lands in, for a player that wants
    to skip content to keep up. ``context.clock`` drives the schedule; ``sleep`` is injectable
    for tests. The context stays the caller's to release.
    """

    def __init__(self, context: GLContext, fps: float, sleep=time.sleep):
        self.context = context
        refresh = getattr(context, "refresh_rate", None)
        lead = 0.5 / refresh if refresh and getattr(context, "vsync", False) else 0.0
        self.pacer = FramePacer(fps, context.clock, sleep, lead)

    @property
    def dropped(self) -> int:
        return self.pacer.dropped

    @property
    def should_close(self) -> bool:
        """True once the viewer closed the window (Escape or the close button)."""
        return self.context.should_close

    def write(self, frame: Renderer) -> None:
        """``frame``: whatever can ``present(screen)`` its last picture (a
        :class:`~render.renderer.Renderer`, a :class:`~render.skeleton.SkeletonRenderer`)."""
        if not callable(getattr(frame, "present", None)):
            raise TypeError("WindowOutput shows a renderer's output; pass the renderer")
        self.pacer.wait()
        frame.present(self.context.screen())
        self.context.swap()
