"""Output files the commands write (``--out GRAPH.npz``, ``--sequence-out``, ``--bvh-out``):
whole or absent, and a failure is one line.

They are written through :func:`capture.durable.atomic_file` (temporary file, fsync, rename;
removed on failure), the one writer of whole files; what cannot be written there (a folder, a
missing folder, a full disk, no permission) is a :class:`~installation.errors.CannotWrite`
naming the path, which the command line prints as one line with exit code 2.
"""
from __future__ import annotations

import errno
import os
from typing import IO, Callable

from capture.durable import atomic_file
from installation.errors import CannotWrite

_WHY = {
    errno.ENOENT: "its folder does not exist",
    errno.ENOTDIR: "a part of the path is not a folder",
    errno.EISDIR: "it is a folder",
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EACCES: "no permission to write there",
    errno.EPERM: "no permission to write there",
    errno.EROFS: "the file system is read-only",
}


def write_file(path: str | os.PathLike, write: Callable[[IO], object], *,
               binary: bool = False) -> None:
    """``write(file)`` fills ``path`` (text, or bytes with ``binary``), atomically."""
    path = os.fspath(path)
    if os.path.isdir(path):
        raise CannotWrite(f"{path}: cannot write it (it is a folder); give a file name")
    in_place = os.path.exists(path) and not os.path.isfile(path)  # a device, a pipe
    try:
        with atomic_file(path, "wb" if binary else "w") as fh:
            write(fh)
    except OSError as exc:
        why = _WHY.get(exc.errno) or exc.strerror or str(exc)
        kept = "" if in_place else "; nothing was left there"
        raise CannotWrite(f"{path}: cannot write it ({why}){kept}; give a path in a writable "
                          "folder with space") from None
