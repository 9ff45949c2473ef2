"""``record``, ``clips`` and ``devices``: the camera side of the installation.

The store defaults to ``$VT_STORE`` or else ``~/.local/share/video-texture/clips``. ``record``
keeps going through camera stalls and reconnects (it reports them on stderr) and keeps the clip
when interrupted with Ctrl-C; a clip is only listed once it is complete.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from capture.errors import EndOfStream
from installation.commands import HelpFormatter, number, positive_seconds
from installation.commands.options import add_store
from installation.errors import UserError

# the library, recorder and sources load OpenCV: imported by the handlers, not for --help


def run_record(args: argparse.Namespace) -> int:
    from capture import ClipLibrary, Recorder, open_source
    from capture.library import check_name
    from capture.registry import parse_spec
    if args.name is not None:  # before the camera is opened or the store made: one line only
        check_name(args.name)
    library = ClipLibrary(args.store)
    for note in library.recovery_notes:
        print(note, file=sys.stderr)
    options = {k: v for k, v in (("width", args.width), ("height", args.height),
                                 ("fps", args.fps)) if v is not None}
    if args.depth and parse_spec(args.source)[0] == "depthai":
        options["depth"] = True  # the OAK's stereo depth, aligned to colour
    with open_source(args.source, **options) as source:
        props = source.properties
        first = _first_frame(source)
        if args.depth and first.depth is None:
            raise UserError(f"--depth: {args.source} delivers no depth; record from an OAK "
                            "camera (--source depthai) or replay a clip folder recorded with "
                            "depth")
        print(f"recording {props.width}x{props.height} at {props.fps:g} fps "
              f"({props.pixel_format}{', with depth' if args.depth else ''}) from "
              f"{props.device}", file=sys.stderr)
        with Recorder(library).start(args.name, fps=props.fps, size=(props.width, props.height),
                                     source=args.source, depth=args.depth) as recorder:
            recorder.write(first)
            _record_loop(source, recorder, args.frames, args.seconds)
            clip = recorder.finish()
    print(f"recorded clip {clip.name!r}: {clip.frames} frames, {clip.duration:.1f} s, "
          f"{clip.size_bytes / 1e6:.1f} MB in {clip.folder}")
    return 0


def _first_frame(source):
    """The first frame (the recording starts from it), waiting through a slow start."""
    for _ in range(5):
        try:
            return source.read(timeout=2.0)
        except EndOfStream:
            break
        except (TimeoutError, ConnectionResetError) as exc:  # the source reconnects
            print(f"warning: {exc}", file=sys.stderr)
    raise UserError(f"{source.spec or 'the source'} gave no frame; check the camera or file")


def _record_loop(source, recorder, frames: int | None, seconds: float | None) -> None:
    end = None if seconds is None else time.monotonic() + seconds
    try:
        while (frames is None or recorder.frames_written < frames) and \
                (end is None or time.monotonic() < end):
            try:
                recorder.write(source.read(timeout=2.0))
            except EndOfStream:
                return
            except (TimeoutError, ConnectionResetError) as exc:  # the source reconnects
                print(f"warning: {exc}", file=sys.stderr)
    except KeyboardInterrupt:
        print("interrupted: keeping what was recorded", file=sys.stderr)


def run_clips(args: argparse.Namespace) -> int:
    from capture import ClipLibrary
    from capture.library import default_store
    root = os.path.abspath(args.store or default_store())
    if os.path.exists(root) and not os.path.isdir(root):
        raise UserError(f"{root} is a file, not a clip store; give the store's folder (--store "
                        "or $VT_STORE)")
    if not os.path.isdir(root):  # listing must not create it (a typo would leave a folder)
        print(f"no clips in {root} (no such folder; record one with 'installation record')")
        return 0
    library = ClipLibrary(root)
    for note in library.recovery_notes:
        print(note, file=sys.stderr)
    clips, problems = library.scan()
    for problem in problems:
        print(f"skipped: {problem}", file=sys.stderr)
    if not clips:
        print(f"no clips in {library.root}")
        return 0
    print(f"{'name':<24} {'frames':>7} {'seconds':>8} {'size':>9} {'MB':>8}  source")
    for c in clips:
        mark = " (recovered)" if c.recovered else ""
        print(f"{c.name:<24} {c.frames:>7} {c.duration:>8.1f} {f'{c.width}x{c.height}':>9} "
              f"{c.size_bytes / 1e6:>8.1f}  {c.source}{mark}")
    return 0


def run_devices(args: argparse.Namespace) -> int:
    from capture.discovery import list_devices
    devices, notes = list_devices(oak_timeout=args.timeout)
    for d in devices:
        print(f"{d.spec:<28} {d.name}  [{d.detail}]")
    if not devices:
        print("no cameras found (no /sys/class/video4linux entries, no OAK device)")
    for note in notes:
        print(note, file=sys.stderr)
    return 0


def register(sub) -> None:
    fmt = HelpFormatter
    p = sub.add_parser("record", help="record one clip from a camera or file into the library",
                       formatter_class=fmt)
    p.add_argument("--source", required=True, metavar="SPEC",
                   help="v4l2:/dev/video0, v4l2:0, v4l2:NAME, depthai, depthai:ID, "
                        "depthai-replay:PATH or replay:PATH")
    limit = p.add_mutually_exclusive_group()
    limit.add_argument("--seconds", type=positive_seconds,
                       help="stop after this long (default: until the source ends or "
                            "Ctrl-C)")
    limit.add_argument("--frames", type=number(int, 1, 100_000_000),
                       help="stop after this many frames")
    add_store(p)
    p.add_argument("--name", default=None, help="clip name (default: the local date and time)")
    p.add_argument("--width", type=number(int, 1, 8192),
                   help="camera width to request (cameras only)")
    p.add_argument("--height", type=number(int, 1, 8192),
                   help="camera height to request (cameras only)")
    p.add_argument("--fps", type=number(float, 0, 1000, above=True),
                   help="camera frame rate to request (cameras only)")
    p.add_argument("--depth", action="store_true",
                   help="record depth with every frame (CLIP/depth/NNNNNN.png, 16-bit mm): an "
                        "OAK camera's stereo depth, or a replayed clip folder's")
    p.set_defaults(handler=run_record)

    p = sub.add_parser("clips", help="list the clips in the library", formatter_class=fmt)
    add_store(p)
    p.set_defaults(handler=run_clips)

    p = sub.add_parser("devices", help="list V4L2 and OAK cameras", formatter_class=fmt)
    p.add_argument("--timeout", type=number(float, 0, 600, above=True), default=3.0,
                   help="longest wait for the OAK search, seconds")
    p.set_defaults(handler=run_devices)

