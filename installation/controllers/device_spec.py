"""The controller spec, parsed in this one place: ``auto | none | hidraw:PATH | replay:FILE``,
and on the command line ``midi:replay:FILE`` (a recorded MIDI performance).

What the ``--controller`` option, the config's ``controller.device``, the device checks and
:func:`~installation.controllers.opening.open_controller` know about a spec comes from here:
:func:`parse_controller_spec` turns the text into a :class:`ControllerSpec` (its kind and
argument), :func:`controller_problem` says what this machine lacks for it.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from installation.errors import UserError

KINDS = ("none", "auto", "hidraw", "replay", "midi")
USAGE = "none, auto, hidraw:/dev/hidrawN, replay:FILE or midi:replay:FILE"
# The config's form: exact words, a device node under /dev, a non-empty file name.
_CONFIG_FORM = re.compile(r"auto|none|hidraw:/dev/\S+|replay:.+")


class ControllerSpecError(UserError):
    """A ``--controller`` value that names no known kind of controller."""


@dataclass(frozen=True)
class ControllerSpec:
    kind: str  # one of KINDS
    argument: str | None = None  # hidraw: the device path; replay, midi: the recording file

    @property
    def steers(self) -> bool:
        """Whether the spec names a controller at all (``none`` does not)."""
        return self.kind != "none"

    @property
    def file(self) -> Path:
        """A replay's recording, ``~`` expanded."""
        return Path(self.argument or "").expanduser()


def parse_controller_spec(spec: str | None, *, strict: bool = False) -> ControllerSpec:
    """The kind and argument of a spec. On the command line (``strict=False``) ``None`` is
    ``none``, surrounding spaces are dropped and ``auto``/``none`` take any case; the config
    (``strict=True``) takes only the exact form, a ``hidraw`` path under ``/dev``."""
    if strict:
        if spec is None or not _CONFIG_FORM.fullmatch(spec):
            raise ControllerSpecError(f"unknown controller {spec!r}: use {USAGE}")
        text = spec
    else:
        text = (spec or "none").strip()
    if text.lower() in ("none", "auto"):
        return ControllerSpec(text.lower())
    if text.startswith("midi:replay:") and not strict:
        return ControllerSpec("midi", text[len("midi:replay:"):])
    for kind in ("hidraw", "replay"):
        if text.startswith(f"{kind}:"):
            return ControllerSpec(kind, text[len(kind) + 1:])
    raise ControllerSpecError(f"unknown controller {spec!r}: use {USAGE}")


def controller_problem(spec: ControllerSpec) -> str | None:
    """What this machine lacks for ``spec`` (a device node, a recording), or None."""
    if spec.kind == "hidraw" and not os.path.exists(spec.argument):
        return (f"{spec.argument} does not exist; plug the controller in, use \"auto\" to take "
                "whichever is connected, or \"none\"")
    if spec.kind in ("replay", "midi") and not spec.file.is_file():
        return (f"no recording at {spec.argument}; record one with "
                "`installation controllers --record FILE` or fix the path")
    return None
