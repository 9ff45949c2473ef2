"""The clip library: one folder per clip in a store directory.

``STORE/NAME/video.avi`` (MJPEG, every frame a key frame) and ``STORE/NAME/meta.json`` (source,
width, height, fps, frames, per-frame timestamps in seconds from the first frame, created). Only
folders with a valid meta.json and a video whose structure matches it (RIFF size, index of as many
frames as meta.json says; see :func:`capture.avi.check`, cheap enough for a scan every few
seconds, no decoding) are clips; a video another program wrote (OpenCV's ``VideoWriter``,
FFmpeg) is one too, as long as its AVI structure is whole. A folder that looks damaged is reported
in ``problems`` (and logged) and skipped, never fatal. A clip recorded with depth has
``STORE/NAME/depth/NNNNNN.png`` and ``"depth": {"units": "mm", "frames": N}`` in meta.json (see
:mod:`capture.depth_frames`); it is only a clip while exactly N depth frames are there. Opening a
library first recovers recordings that a crash left behind (see :mod:`capture.partial`).

The default store is ``$VT_STORE`` or else ``~/.local/share/video-texture/clips``.
"""
from __future__ import annotations

import errno
import json
import logging
import os
import shutil
from dataclasses import dataclass, replace

from capture.avi import check as check_avi
from capture.clip_file import ClipError
from capture.depth_frames import UNITS as DEPTH_UNITS
from capture.depth_frames import depth_problem
from capture.durable import fsync_dir, tree_bytes
from capture.partial import META, PREFIX, VIDEO, drop_leftovers, is_locked, recover

log = logging.getLogger(__name__)
MAX_NAME_BYTES = 255 - len(PREFIX)  # a file name's limit, less the recording folder's prefix


_CANNOT_MAKE = {errno.ENOENT: "a folder cannot be made there", errno.EACCES: "no permission",
                errno.EPERM: "no permission", errno.EROFS: "the file system is read-only",
                errno.ENOSPC: "the disk is full", errno.ENOTDIR: "a part of it is a file"}


class StoreError(ClipError):
    """The clip store cannot be made or used where it is asked for."""


def default_store() -> str:
    return os.environ.get("VT_STORE") or os.path.expanduser("~/.local/share/video-texture/clips")


@dataclass(frozen=True)
class ClipInfo:
    name: str
    folder: str
    source: str
    width: int
    height: int
    fps: float
    frames: int
    timestamps: tuple[float, ...]
    created: str  # ISO 8601, UTC
    recovered: bool  # True when rebuilt from an interrupted recording
    size_bytes: int
    depth_frames: int = 0  # one per video frame when the clip has depth, else 0

    @property
    def has_depth(self) -> bool:
        return self.depth_frames > 0

    @property
    def video(self) -> str:
        return os.path.join(self.folder, VIDEO)

    @property
    def duration(self) -> float:
        return self.frames / self.fps


def read_clip(folder: str) -> ClipInfo:
    """The clip in ``folder``; :class:`ClipError` saying what is wrong if it is not one."""
    try:
        with open(os.path.join(folder, META)) as f:
            meta = json.load(f)
    except FileNotFoundError:
        raise ClipError(
            f"{folder}: no {META}; not a clip, or its recording never finished") from None
    except (OSError, ValueError) as exc:
        raise ClipError(f"{folder}: unreadable {META} ({exc})") from exc
    try:
        info = ClipInfo(name=os.path.basename(folder), folder=folder, source=str(meta["source"]),
                        width=int(meta["width"]), height=int(meta["height"]),
                        fps=float(meta["fps"]), frames=int(meta["frames"]),
                        timestamps=tuple(float(t) for t in meta["timestamps"]),
                        created=str(meta["created"]), recovered=bool(meta.get("recovered")),
                        size_bytes=tree_bytes(folder))
    except (KeyError, TypeError, ValueError) as exc:
        raise ClipError(f"{folder}: {META} lacks or garbles a field ({exc!r})") from exc
    # NaN and Infinity are JSON to Python's reader: a clip of NaN fps lasted "nan" seconds
    if (info.frames <= 0 or len(info.timestamps) != info.frames
            or not 0 < info.fps < float("inf")):
        raise ClipError(f"{folder}: {META} is inconsistent ({info.frames} frames, "
                        f"{len(info.timestamps)} timestamps, fps {info.fps})")
    try:
        problem = check_avi(info.video, info.frames)
    except OSError as exc:
        raise ClipError(f"{folder}: video missing ({exc})") from exc
    if problem is not None:
        raise ClipError(f"{folder}: {VIDEO} {problem}; remove the clip or restore it from a "
                        f"backup")
    if "depth" in meta:
        return replace(info, depth_frames=_depth_frames(folder, meta["depth"], info.frames))
    return info


def _depth_frames(folder: str, declared, frames: int) -> int:
    """The depth frame count of a clip whose meta.json declares depth, after checking that
    the declaration is sane and the depth folder holds exactly one frame per video frame."""
    try:
        units, count = declared["units"], int(declared["frames"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ClipError(f"{folder}: {META} garbles its depth entry ({exc!r})") from exc
    if units != DEPTH_UNITS or count != frames:
        raise ClipError(f"{folder}: {META} declares depth in {units!r} for {count} frames; "
                        f"a clip's depth is in {DEPTH_UNITS!r}, one per video frame ({frames})")
    problem = depth_problem(folder, count)
    if problem is not None:
        raise ClipError(f"{folder}: {problem}; remove the clip or restore it from a backup")
    return count


class ClipLibrary:
    """Clips in ``root`` (created if missing). ``recover=False`` leaves crash leftovers alone."""

    def __init__(self, root: str | None = None, *, recover: bool = True):
        self.root = os.path.abspath(root or default_store())
        try:
            os.makedirs(self.root, exist_ok=True)
        except OSError as exc:
            why = ("it is a file, not a folder" if os.path.exists(self.root) else
                   _CANNOT_MAKE.get(exc.errno) or exc.strerror or str(exc))
            raise StoreError(f"{self.root}: cannot be the clip store ({why}); give a folder this "
                             "user can create or write (--store, $VT_STORE or library.store)"
                             ) from None
        self.recovery_notes: list[str] = []
        if recover:
            self.recover()

    def recover(self) -> list[str]:
        """Finish or remove recordings whose process died, and clear a recording's side files
        (a stray lock) out of published clips; return what was done."""
        notes = []
        for entry in sorted(os.listdir(self.root)):
            folder = os.path.join(self.root, entry)
            if entry.startswith(".removing-"):  # a removal cut short: finish it
                shutil.rmtree(folder, ignore_errors=True)
            elif entry.startswith(PREFIX) and os.path.isdir(folder) and not is_locked(folder):
                _, note = recover(folder, self.root)
                log.info(note)
                notes.append(note)
            elif not entry.startswith(".") and os.path.isfile(os.path.join(folder, META)):
                stray = drop_leftovers(folder)  # published by an older run with its side files
                if stray:
                    note = (f"removed the recording's leftover {', '.join(stray)} from "
                            f"clip {entry!r}")
                    log.info(note)
                    notes.append(note)
        self.recovery_notes += notes
        return notes

    def scan(self) -> tuple[list[ClipInfo], list[ClipError]]:
        """(valid clips oldest first, problems with damaged folders)."""
        clips, problems = [], []
        for entry in sorted(os.listdir(self.root)):
            folder = os.path.join(self.root, entry)
            if entry.startswith(".") or not os.path.isdir(folder):
                continue
            try:
                clips.append(read_clip(folder))
            except ClipError as exc:
                if not os.path.isdir(folder):  # removed (retention) while being read: not damage
                    continue
                log.info("skipping damaged clip: %s", exc)
                problems.append(exc)
        clips.sort(key=lambda c: (c.created, c.name))
        return clips, problems

    def clips(self) -> list[ClipInfo]:
        return self.scan()[0]

    def names(self) -> set[str]:
        return {entry for entry in os.listdir(self.root) if not entry.startswith(".")}

    def get(self, name: str) -> ClipInfo:
        return read_clip(self._folder(name))

    def video_path(self, name: str) -> str:
        return self.get(name).video

    def remove(self, name: str) -> None:
        """Delete a clip: renamed away first, so a crash mid-delete leaves no half clip listed."""
        folder = self._folder(name)
        if not os.path.isdir(folder):
            raise ClipError(f"no clip named {name!r} in {self.root}")
        doomed = os.path.join(self.root, f".removing-{name}")
        os.rename(folder, doomed)
        fsync_dir(self.root)
        shutil.rmtree(doomed)

    def enforce_retention(self, max_clips: int | None = None, max_bytes: int | None = None,
                          keep: tuple[str, ...] = ()) -> list[str]:
        """Remove the oldest clips (except ``keep``) until both limits hold; return removed."""
        clips = self.clips()
        removed = []
        total = sum(c.size_bytes for c in clips)
        for clip in list(clips):
            over_count = max_clips is not None and len(clips) > max_clips
            over_bytes = max_bytes is not None and total > max_bytes
            if not (over_count or over_bytes):
                break
            if clip.name in keep:
                continue
            self.remove(clip.name)
            clips.remove(clip)
            total -= clip.size_bytes
            removed.append(clip.name)
        return removed

    def _folder(self, name: str) -> str:
        check_name(name)
        return os.path.join(self.root, name)


def check_name(name: str) -> None:
    """Refuse a name the library would never list: a leading dot hides a folder from every
    listing (and from retention), a slash leaves the store, a control character (a newline)
    splits the lines of every table and log that names the clip, and a name longer than the
    file system takes with the recording's prefix cannot be recorded."""
    if not name or name.startswith(".") or os.sep in name or not name.isprintable():
        raise ClipError(f"{name!r} is not a clip name (no slashes, no leading dot, no control "
                        "characters); choose another name")
    if len(os.fsencode(name)) > MAX_NAME_BYTES:
        raise ClipError(f"a clip name of {len(os.fsencode(name))} bytes is too long (at most "
                        f"{MAX_NAME_BYTES}); choose a shorter name")
