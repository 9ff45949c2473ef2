"""Files a person names on the command line: the outputs (``--out GRAPH.npz``,
``--sequence-out``, ``--bvh-out``, ``--masks-out DIR``) whole or absent, the inputs (a corpus, a
BVH, a JSON file) read or refused, and either way a failure is one line.

Outputs are checked when the options are parsed (:func:`check_output`: a folder where a file
is asked for, a folder that does not exist), so a long analysis never ends in a refusal it
could have given at once; then written through :func:`capture.durable.atomic_file` (temporary
file, fsync, rename; removed on failure), the one writer of whole files. What cannot be
written there (a full disk, no permission) is a :class:`~installation.errors.CannotWrite`
naming the path, which the command line prints as one line with exit code 2. Inputs that
cannot be read (no permission, a folder, not UTF-8, more text than :data:`MAX_INPUT_BYTES`,
JSON nested past what a parser can follow) are a :class:`~installation.errors.UserError` the
same way.
"""
from __future__ import annotations

import errno
import json
import os
import stat
from pathlib import Path
from typing import IO, Callable, Iterable

from capture.durable import atomic_file
from installation.errors import CannotWrite, UserError

MAX_NAME_BYTES = 255 - 14  # a file name's limit, less what the atomic writer's temporary adds
MAX_INPUT_BYTES = 256 * 2**20  # the most text read whole from one file a person names
_WHY = {
    errno.ENOENT: "its folder does not exist",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.EISDIR: "it is a folder",
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EACCES: "no permission to write there",
    errno.EPERM: "no permission to write there",
    errno.EROFS: "the file system is read-only",
    errno.ENAMETOOLONG: "the name is too long",
}
_WHY_READ = {
    errno.ENOENT: "it does not exist",
    errno.EISDIR: "it is a folder",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.EACCES: "no permission to read it",
    errno.EPERM: "no permission to read it",
    errno.ENAMETOOLONG: "the name is too long",
}


def check_output(path: str | os.PathLike, *, folder: bool = False) -> None:
    """Refuse, before any work, an output that cannot be made: for a file (``folder`` False)
    a folder in its place; for a folder of outputs a file in its place; for either, a place
    whose folder does not exist, is not one or takes no files from this user. A device or a
    pipe (``/dev/stdout``) is written in place and passes. A full disk is only found by
    writing."""
    path = os.fspath(path)
    if not path:
        raise CannotWrite("an empty path; give a file name")
    if os.path.exists(path) and not os.path.isfile(path) and not os.path.isdir(path):
        return
    if folder and os.path.exists(path) and not os.path.isdir(path):
        raise CannotWrite(f"{path}: cannot write into it (it is a file, not a folder); give a "
                          "folder, new or existing")
    if not folder and os.path.isdir(path):
        raise CannotWrite(f"{path}: cannot write it (it is a folder); give a file name")
    name = len(os.fsencode(os.path.basename(os.path.abspath(path))))
    if name > MAX_NAME_BYTES and not os.path.exists(path):
        raise CannotWrite(f"{path}: cannot write it (a name of {name} bytes; at most "
                          f"{MAX_NAME_BYTES}); give a shorter name")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        why = "does not exist" if not os.path.exists(parent) else "is not a folder"
        raise CannotWrite(f"{path}: cannot write it (its folder {parent} {why}); make the "
                          "folder first or give another path")
    where = path if folder and os.path.isdir(path) else parent  # the temporary goes there
    if not os.access(where, os.W_OK | os.X_OK):
        raise CannotWrite(f"{path}: cannot write it (no permission to write in {where}); give "
                          "a path in a folder this user can write")


def write_file(path: str | os.PathLike, write: Callable[[IO], object], *,
               binary: bool = False) -> None:
    """``write(file)`` fills ``path`` (text, or bytes with ``binary``), atomically."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise CannotWrite(f"{path}: cannot write it (it is a folder); give a file name")
    try:
        with atomic_file(path, "wb" if binary else "w") as fh:
            write(fh)
    except OSError as exc:
        raise cannot_write(path, exc) from None


def cannot_write(path: str | os.PathLike, exc: OSError) -> CannotWrite:
    """The one line for a write through :func:`~capture.durable.atomic_file` that failed."""
    path = os.fspath(path)
    in_place = os.path.exists(path) and not os.path.isfile(path)  # a device, a pipe
    return CannotWrite(f"{path}: cannot write it ({_reason(exc)})"
                       f"{'' if in_place else '; nothing was left there'}; give a path in a "
                       "writable folder with space")


def write_folder(folder: str | os.PathLike, files: Iterable[tuple[str, bytes]],
                 what: str = "file") -> int:
    """Write each ``(name, data)`` of ``files`` into ``folder`` (made if missing; its parent
    must exist); returns how many. Each write is checked (``cv2.imwrite`` says nothing of a
    full disk: its last buffer's failure is lost), and a failure removes every file this call
    wrote, and the folder if this call made it, before it raises :class:`CannotWrite`."""
    folder = Path(folder)
    check_output(folder, folder=True)
    made = not folder.exists()
    written: list[Path] = []
    try:
        folder.mkdir(exist_ok=True)
        for name, data in files:
            written.append(folder / name)
            with open(written[-1], "wb") as fh:
                fh.write(data)
    except OSError as exc:
        for done in written:
            done.unlink(missing_ok=True)
        if made:
            folder.rmdir()
        raise CannotWrite(f"{written[-1] if written else folder}: cannot write the {what} "
                          f"({_reason(exc)}); removed the {max(len(written) - 1, 0)} written "
                          "before it; give a folder on a disk with space") from None
    return len(written)


class JsonLines:
    """A JSON Lines file written one object a line (a controller's or a MIDI port's
    recording) through :func:`~capture.durable.atomic_file`: it appears whole when closed, and
    a failed write (a full disk) removes it and is one :class:`CannotWrite` line. Leaving the
    ``with`` block on an exception other than Ctrl-C discards it; Ctrl-C keeps what was
    written (the recording a person stopped)."""

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        self._writer = atomic_file(self.path, "w")
        try:
            self._file = self._writer.__enter__()
        except OSError as exc:
            raise cannot_write(self.path, exc) from None

    def write(self, obj: dict) -> None:
        try:
            self._file.write(json.dumps(obj) + "\n")
        except OSError as exc:
            self._finish(exc)
            raise cannot_write(self.path, exc) from None

    def close(self) -> None:
        """Finish the file (fsync, rename into place); safe to call twice."""
        try:
            self._finish(None)
        except OSError as exc:
            raise cannot_write(self.path, exc) from None

    def _finish(self, exc: BaseException | None) -> None:
        file, self._file = self._file, None
        if file is not None:
            self._writer.__exit__(*((type(exc), exc, exc.__traceback__) if exc else (None,) * 3))

    def __enter__(self) -> JsonLines:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None or issubclass(kind, KeyboardInterrupt):
            self.close()
        else:
            self._finish(value)


class InputRefused(OSError):
    """An input :func:`read_bounded` does not read (a device, too much text); its text is the
    reason alone, as the readers that quote an OSError already name the file."""

    def __str__(self) -> str:
        return self.strerror


def read_bounded(path: str | os.PathLike) -> str:
    """The UTF-8 text of ``path`` read whole, but never more than :data:`MAX_INPUT_BYTES`, and
    never from a device: a huge file or ``/dev/zero`` named by mistake would otherwise take the
    machine's memory before anything could be said about it (and a device is refused at once,
    not read to the limit: a controller recording waited for is tried again and again). Either
    is an OSError saying so, which every reader of such a file already turns into its one
    line, as it does a missing file. A pipe is read (``/dev/stdin`` from ``|``)."""
    path = os.fspath(path)
    mode = os.stat(path).st_mode
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        raise InputRefused(errno.ENODEV, "it is a device, not a file")
    limit = MAX_INPUT_BYTES
    too_large = InputRefused(errno.EFBIG, f"it holds more than {limit / 2**20:g} MB of text, "
                             "more than any input of this program")
    with open(path, encoding="utf-8") as fh:
        if os.path.isfile(path) and os.fstat(fh.fileno()).st_size > limit:
            raise too_large
        text = fh.read(limit + 1)
    if len(text) > limit:  # a pipe, whose size is only known by reading
        raise too_large
    return text


def read_text(path: str | os.PathLike, what: str) -> str:
    """The UTF-8 text of ``path``, or one :class:`UserError` saying why not and asking for
    ``what`` ("a BVH file")."""
    path = os.fspath(path)
    try:
        return read_bounded(path)
    except UnicodeDecodeError:
        raise UserError(f"{path}: cannot read it (it is not UTF-8 text); give {what}") from None
    except OSError as exc:
        why = _WHY_READ.get(exc.errno) or exc.strerror or str(exc)
        raise UserError(f"{path}: cannot read it ({why}); give {what}") from None


def read_json(path: str | os.PathLike, what: str):
    """The JSON document in ``path``, or one :class:`UserError` (unreadable, not JSON, or
    nested deeper than Python's parser follows: a 100,000-deep list is a RecursionError)."""
    text = read_text(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(f"{os.fspath(path)}: not JSON ({exc}); give {what}") from None
    except RecursionError:
        raise UserError(f"{os.fspath(path)}: nested too deep to read; give {what}") from None


def _reason(exc: OSError) -> str:
    return _WHY.get(exc.errno) or exc.strerror or str(exc)
