"""``demo``: the installation on its embedded default, with nothing plugged in.

The bundled clip (package data, so it is there wherever the package is installed) is replayed as
the camera; motion in it starts a recording, so the whole pipeline runs: record -> analyse while
recording -> play the visitor's clip, region by region. Until the visitor's clip is playable the
bundled clip itself plays as the attract texture (the gallery's opening clip, prepared before
the first frame), so the picture moves from the first frame instead of starting black. The demo
succeeds only if a recorded clip was actually on screen: a clip that does not open, or a run
that never showed a recording (only the opening texture, or black), is an error, never a report
of success.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from contextlib import contextmanager
from importlib import resources
from pathlib import Path

from installation.commands import HelpFormatter, output_folder, positive_seconds
from installation.errors import UserError

CLIP = "tree.avi"  # in installation/data: the tree through a window (OpenCV's sample)
NEEDS_BYTES = 64 << 20  # free space under --out: a few 4 s recordings, their video and the log

DEMO_CONFIG = """
# The embedded default: the bundled clip replayed as the camera, no controller, headless output
# into a video file; regions found from the recorded clip's motion.
[camera]
source = "replay:{clip}"
width = {width}
height = {height}
fps = {fps}

[library]
store = "{out}/demo-library"

[recording]
seconds = 4
trigger = "motion"
cooldown_seconds = 12

[texture]
regions = "auto"

[display]
output = "{output}"
fullscreen = false
size = [640, 480]
path = "{out}/demo.avi"

[controller]
device = "none"

[attract]
clip_seconds = 8
idle_seconds = 5

[status]
listen = "127.0.0.1:0"

[logging]
path = "{out}/demo.log"
"""


@contextmanager
def bundled_clip():
    """The demo's clip as a file path (``as_file`` extracts it where the package is zipped)."""
    with resources.as_file(resources.files("installation") / "data" / CLIP) as path:
        yield Path(path)


def check_clip(path: Path):
    """The clip's frames, or a :class:`UserError` saying the installed package is damaged."""
    from capture import ClipError, load_clip
    try:
        return load_clip(str(path))
    except ClipError as exc:
        raise UserError(f"the demo's bundled clip cannot be read ({exc}); the package is "
                        "incomplete or damaged: reinstall it (pip install --force-reinstall .)"
                        ) from None


class ShownFrames:
    """Counts the drawn frames that showed a recorded clip (not black, not the opening clip)
    and which clips they were; ``opening``: the frames that showed the opening clip."""

    def __init__(self):
        self.frames = 0
        self.opening = 0
        self.clips: list[str] = []

    def __call__(self, gallery) -> None:
        if gallery.show is not None and gallery.show_clip is gallery.opening:
            self.opening += 1
        elif gallery.show is not None:
            self.frames += 1
            if gallery.show.clip_id not in self.clips:
                self.clips.append(gallery.show.clip_id)


def check_space(out: Path) -> None:
    """Refuse a folder on a disk without room for the demo, before anything is written there:
    a gallery on a full disk plays on (records nothing, logs what it can), which for a demo
    is a run that proves nothing."""
    free = shutil.disk_usage(out if out.is_dir() else out.parent).free
    if free < NEEDS_BYTES:
        raise UserError(f"--out {out}: only {free / 2**20:.1f} MB free there; the demo records "
                        f"clips, a video and a log into it and needs {NEEDS_BYTES >> 20} MB: "
                        "free some space or give a folder on another disk")


def cmd_demo(args: argparse.Namespace) -> int:
    from installation.commands.run import run_gallery
    from installation.runtime.config import parse_config
    out = Path(args.out).resolve()
    check_space(out)
    output = "window" if os.environ.get("DISPLAY") and not args.headless else "video"
    with bundled_clip() as clip:
        loaded = check_clip(clip)
        height, width = loaded.frames.shape[1:3]
        out.mkdir(parents=True, exist_ok=True)
        config = parse_config(DEMO_CONFIG.format(clip=clip, width=width, height=height,
                                                 fps=loaded.fps, out=out, output=output),
                              "<embedded demo config>")
        shown = ShownFrames()
        started = time.monotonic()
        code = run_gallery(config, args.seconds, on_frame=shown, opening=str(clip))
        seconds = time.monotonic() - started
    if code != 0:
        return code
    if not shown.frames:
        before = (f"only the bundled clip's texture ({shown.opening} frames)" if shown.opening
                  else "only black")
        raise UserError(f"the demo ran {seconds:.0f} s but showed no recorded clip, {before}: "
                        f"no recording became playable; see the log {out / 'demo.log'}")
    where = "a window" if output == "window" else str(out / "demo.avi")
    print(f"demo: ran the installation for {seconds:.0f} s on the bundled clip {CLIP}; "
          f"{shown.frames} frames showed {', '.join(shown.clips)}; output: {where}; clips "
          f"recorded into {out / 'demo-library'}; log: {out / 'demo.log'}", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("demo", help="the embedded default: the bundled clip as the camera, "
                                    "headless output, no controller", formatter_class=HelpFormatter)
    p.add_argument("--seconds", type=positive_seconds, default=20.0, help="how long to run")
    p.add_argument("--out", type=output_folder, default="out", metavar="DIR",
                   help="folder for the video, library and log")
    p.add_argument("--headless", action="store_true", help="render to a file even with a display")
    p.set_defaults(handler=cmd_demo)
