"""The gallery's output and picture size, from the [display] and [camera] config."""
from __future__ import annotations

import logging
import os

import cv2

import render
from capture import ClipError, ClipLibrary, parse_spec
from capture.errors import SourceNotFound
from capture.replay import replayed_files
from installation.runtime.config import GalleryConfig

log = logging.getLogger(__name__)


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


REPORT_EVERY = 30  # frames between two updates of the NDI source's line on the status page


def ndi_detail(ndi) -> str:
    """The NDI source's line on the status page: its name, its receivers, what it skipped."""
    receivers = ndi.receivers()
    taken = "" if receivers is None else f"; {receivers} receiver{'s' * (receivers != 1)}"
    return f"sending as {ndi.name}{taken}; {ndi.skipped} frames skipped for the network"


class ForwardedOutput(render.Output):
    """An output in front of ``main``: what the show asks of an output (its dropped frames,
    its window's close, its pacer) is ``main``'s, however many stand in front of it."""

    main: render.Output

    @property
    def dropped(self) -> int:
        return self.main.dropped

    @property
    def should_close(self) -> bool:
        return getattr(self.main, "should_close", False)

    @property
    def pacer(self):
        """The main output's pacer, None where it is not paced (the leader's sync sends each
        frame's time from it)."""
        return getattr(self.main, "pacer", None)

    def shown(self, frame):
        return self.main.shown(frame)


class ShowOutputs(ForwardedOutput):
    """The main output and the NDI source beside it: each picture goes to both. The main
    output is what the viewer sees (its pacing, its dropped frames, its window's close);
    a source that stops is one line in the log and on the status page, and the show goes on."""

    def __init__(self, main: render.Output, ndi, board=None):
        self.main, self.ndi, self.board = main, ndi, board
        self._said_failure = False

    def write(self, frame) -> None:
        self.main.write(frame)
        if self.ndi.failure is None:
            self.ndi.write(frame)
            if self.board is not None and self.ndi.frames % REPORT_EVERY == 1:
                self.board.set_device("ndi", "ok", ndi_detail(self.ndi))
        elif not self._said_failure and self.board is not None:
            self._said_failure = True
            self.board.set_device("ndi", "failed", self.ndi.failure)

    def close(self) -> None:
        try:
            self.main.close()
        finally:
            self.ndi.close()


class BlendedOutput(ForwardedOutput):
    """``[display] blend``: the soft edges as the last pass over each picture, whatever drew
    it (the flat renderer, the portrait, the sprites over them), before ``main`` (the main
    output and the NDI source) takes it."""

    def __init__(self, main: render.Output, context, blend, size: tuple[int, int]):
        from render.blend import BlendedPicture  # GL modules: only when a blend is set
        self.main = main
        self.picture = BlendedPicture(getattr(context, "ctx", context), blend, size)

    def write(self, frame) -> None:
        self.main.write(self.picture.take(frame))

    def shown(self, frame):
        """The last picture with its bands ramped (what :meth:`write` passed on), not
        ``frame``: the soft edges are part of what the projector shows."""
        return self.main.shown(self.picture)

    def close(self) -> None:
        try:
            self.main.close()
        finally:
            self.picture.release()


def make_output(cfg: GalleryConfig, context, fps: float, pace: bool = True,
                board=None) -> render.Output:
    """The output [display] names, with the NDI source beside it where ``outputs`` has
    "ndi"; ``board`` (the status board) is told how the source is; each picture soft-edged
    first where ``blend`` sets a band."""
    output = _outputs(cfg, context, fps, pace, board)
    blend = cfg.display.blend and cfg.display.blend.edge_blend()
    if not blend or not blend.active:
        return output
    return BlendedOutput(output, context, blend, tuple(cfg.display.size))


def _outputs(cfg: GalleryConfig, context, fps: float, pace: bool, board) -> render.Output:
    main = _main_output(cfg, context, fps, pace)
    if not cfg.display.ndi:
        return main
    from render.ndi import NdiOutput, NdiUnavailable  # loads the binding only when asked
    try:
        ndi = NdiOutput(context, tuple(cfg.display.size), fps, cfg.display.ndi_name)
    except NdiUnavailable as exc:
        log.warning("NDI output off: %s; the show goes on without it", exc,
                    extra={"part": "ndi"})
        if board is not None:
            board.set_device("ndi", "missing", str(exc))
        return main
    log.info("NDI source %r at %dx%d", ndi.name, *cfg.display.size)
    if board is not None:
        board.set_device("ndi", "ok", ndi_detail(ndi))
    return ShowOutputs(main, ndi, board)


def _main_output(cfg: GalleryConfig, context, fps: float, pace: bool) -> render.Output:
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
