"""One module per CLI command group; each defines ``register(subparsers)``. Beside them, what
only the commands use: ``clip_analysis`` (a clip file through the core, with ``progress`` bars)
and ``plot`` (the ``--plot`` images).

A handler returns the process exit code. Bad input raises :class:`installation.errors.UserError`
(a failed write :class:`~installation.errors.CannotWrite`; the capture and render packages raise
their own roots' errors); ``cli.main`` turns any of the three roots into one line on stderr and
exit code 2, never a traceback. Anything else is a bug and keeps its traceback.
"""

import argparse
import math
import os
import re
from contextlib import contextmanager

from installation.errors import CannotWrite, UserError
from installation.files import check_output
from installation.texture.settings import SETTINGS, Bounds


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends "(default: X)" to an option's help, except where there is no default to show
    (None) or the help already says what the default is."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default is None or "default" in text:
            return text
        return super()._get_help_string(action)


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the command and where help is, not the
    whole usage block: what a person (or a log) reads is the problem.

    A value that starts with a minus and a digit is a value, never an option: ``--view -12,0``
    and ``--target -3:4`` read as written (argparse's own test only passes a lone number such
    as ``-12``, so the natural spelling of a list with a negative first value was refused with
    "expected one argument"). No option of ours starts with a digit, so nothing is lost."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def number(kind: type = float, low: float | None = None, high: float | None = None, *,
           above: bool = False, below: bool = False):
    """An argparse ``type`` for a finite number in [low, high] (``above``/``below``: excluding
    that end). The one check behind every numeric option: NaN and infinity never pass (a NaN
    compares false with every bound, so ``--seconds nan`` would run forever), and each option's
    range keeps the work one value can ask for bounded."""
    return bounded(Bounds(kind, low, high, above, below))


def setting(name: str):
    """The argparse ``type`` of a method setting, bounded as the config and the core bound it."""
    return bounded(SETTINGS[name])


def bounded(bounds: Bounds):
    def parse(text: str):
        try:
            value = bounds.kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {'a whole number' if bounds.kind is int else 'a number'}"
            ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if not bounds.holds(value):
            raise argparse.ArgumentTypeError(
                f"{text} is out of range; it must be {bounds.describe()}")
        return value

    parse.__name__ = bounds.kind.__name__  # argparse names the type in its own messages
    return parse


def output_file(text: str) -> str:
    """An argparse ``type`` for a file an option writes (``--out``, ``--sequence-out``):
    refused at once when a folder is in its place or its folder does not exist."""
    return _output(text, folder=False)


def output_video(text: str) -> str:
    """An argparse ``type`` for a video an option writes (``--out VIDEO``): an
    :func:`output_file` whose suffix names a codec, so that a typo in it is refused with the
    options instead of after the analysis and the rendering it would end."""
    from render.outputs import FOURCC_BY_SUFFIX
    output_file(text)
    if os.path.splitext(text)[1].lower() not in FOURCC_BY_SUFFIX:
        raise argparse.ArgumentTypeError(f"{text}: no video codec for that suffix; use one of "
                                         f"{', '.join(sorted(FOURCC_BY_SUFFIX))}")
    return text


def output_folder(text: str) -> str:
    """An argparse ``type`` for a folder an option writes files into (``--masks-out DIR``):
    refused at once when a file is in its place or the folder above it does not exist."""
    return _output(text, folder=True)


def cannot_write(option: str, path: str, exc: OSError) -> UserError:
    """The one line a command says when the file an option names cannot be written there (the
    folder is gone or takes no files): ``--out PATH: cannot write there (why); give ...``."""
    return UserError(f"{option} {path}: cannot write there ({exc.strerror or exc}); give a path "
                     "in a writable folder")


@contextmanager
def writing_out(path: str | None):
    """Around a command's rendering to ``--out PATH``: an OSError is :func:`cannot_write`'s one
    line, but for the output's own :class:`render.OutputError`, which says more itself."""
    try:
        yield
    except OSError as exc:
        from render import OutputError
        if isinstance(exc, OutputError):
            raise
        raise cannot_write("--out", path, exc) from None


def _output(text: str, folder: bool) -> str:
    try:
        check_output(text, folder=folder)
    except CannotWrite as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def monitor_choice(text: str) -> int | str:
    """``--monitor 1`` is the second monitor; any other text is part of a monitor's name."""
    return int(text) if text.isdigit() else text


positive_seconds = number(float, 0, 366 * 24 * 3600, above=True)  # every --seconds: up to a year
rng_seed = number(int, 0, 2**32 - 1)  # what numpy's generators take
