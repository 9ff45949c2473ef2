"""The ``installation`` command line: one sub-command per job, each in installation/commands/."""
from __future__ import annotations

import importlib
import os
import sys

# OpenCV's and FFmpeg's own warnings ("[mjpeg @ 0x...] overread 8") say nothing a person can act
# on beside our one line about the clip; they are shown only when asked for by setting these.
os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET

from installation.commands import HelpFormatter, OneLineParser  # noqa: E402 (after the env)
from capture.errors import CaptureError  # noqa: E402
from installation.errors import InstallationError  # noqa: E402
from render.errors import RenderError  # noqa: E402

# One line per module, so that parallel work adds commands without touching each other's lines.
COMMAND_MODULES = (
    "installation.commands.texture",
    "installation.commands.run",
    "installation.commands.demo",
    "installation.commands.controllers",
    "installation.commands.capture",
    "installation.commands.text",
    "installation.commands.motion",
    "installation.commands.sprite",
    "installation.commands.flow",
    "installation.commands.portrait",
)


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="installation",
        description="A live-camera video-texture installation (Schödl et al., SIGGRAPH 2000).",
        formatter_class=HelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (InstallationError, CaptureError, RenderError) as exc:
        # the three packages' roots carry messages written for people (bad input, a device, a
        # write that failed); anything else, a numpy ValueError say, is a bug and keeps its
        # traceback
        print(f"installation {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
