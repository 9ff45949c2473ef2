"""The gallery's output and picture size, from the [display] and [camera] config."""
from __future__ import annotations

import os

import cv2

import render
from capture import ClipError, ClipLibrary, parse_spec
from capture.errors import SourceNotFound
from capture.replay import replayed_files
from installation.runtime.config import GalleryConfig


class PacedOutput(render.Output):
    """Headless outputs paced at the display rate, so a headless run behaves like a screen
    (the camera replay and a controller recording line up in real time); ``pace=False`` runs
    as fast as it can (the soak test)."""

    def __init__(self, inner: render.Output | None, fps: float, context, pace: bool):
        self.inner = inner
        self.pacer = render.FramePacer(fps, context.clock) if pace else None

    @property
    def dropped(self) -> int:
        return self.pacer.dropped if self.pacer else 0

    def write(self, frame) -> None:
        if self.pacer is not None:
            self.pacer.wait()
        if self.inner is not None:
            self.inner.write(frame)

    def close(self) -> None:
        if self.inner is not None:
            self.inner.close()


def make_output(cfg: GalleryConfig, context, fps: float, pace: bool = True) -> render.Output:
    d = cfg.display
    if d.output == "window":
        return render.WindowOutput(context, fps)
    inner = None
    if d.output == "video":
        try:
            inner = render.VideoFileOutput(str(d.path), fps=fps, size=tuple(d.size))
        except OSError as exc:
            raise render.OutputError(f"display.path: {exc}; give a file in a writable "
                                     "folder") from exc
    elif d.output == "png":
        inner = render.PngOutput(str(d.path))
    return PacedOutput(inner, fps, context, pace)


def source_size_for(cfg: GalleryConfig, library: ClipLibrary) -> tuple[int, int]:
    """The size regions are composited at: the camera's picture (a replayed file's own size),
    else the newest library clip's."""
    scheme, arg = parse_spec(cfg.camera.source)
    if scheme in ("replay", "depthai-replay"):
        try:  # a video file, or a library clip folder's video
            video = replayed_files(os.path.expanduser(arg), scheme)[0]
        except (SourceNotFound, ClipError):
            video = arg  # the camera part says what is wrong with it
        cap = cv2.VideoCapture(video)
        try:
            w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        finally:
            cap.release()
        if w > 0 and h > 0:
            return w, h
    return cfg.camera.width, cfg.camera.height
