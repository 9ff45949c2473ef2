"""The ``installation`` command line: one sub-command per job, each in installation/commands/."""
from __future__ import annotations

import argparse
import importlib
import sys

from installation.commands import HelpFormatter
from installation.errors import UserError

# One line per module, so that parallel work adds commands without touching each other's lines.
COMMAND_MODULES = (
    "installation.commands.texture",
    "installation.commands.run",
    "installation.commands.controllers",
    "installation.commands.capture",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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
    except (UserError, ValueError, OSError) as exc:
        # ValueError/OSError raised by our own modules carry messages written for people
        # (ClipError, device errors); anything else is a bug and keeps its traceback.
        print(f"installation {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
