"""A clip while it is being recorded, and its recovery after a crash.

It lives in ``STORE/.recording-NAME/``: ``partial.json`` (what the recording is), ``video.avi``
(appended frame by frame, see :mod:`capture.avi`), ``timestamps.txt`` (one line per frame) and a
``lock`` file held with ``flock`` for as long as its process lives; a recording with depth adds
``depth/NNNNNN.png`` (see :mod:`capture.depth_frames`). Each frame is handed to the kernel as it
is appended (the video, then its timestamp), so a process that ends at any instant (killed, or
leaving a finish that a bounded shutdown would not wait for) loses no frame it appended.
``sync()`` runs at least once a second: the video first, then the depth, then the timestamps,
so every timestamp line names a frame that is on disk, and a power loss loses at most the last
second. A crash can leave the video and the depth
at different lengths; recovery keeps the frames both have. The leading dot keeps it out of every
listing; :func:`recover` turns an unlocked one into a shorter whole clip (or leaves it for a
later try when even that cannot be written), or removes it when it holds no complete frame.
"""
from __future__ import annotations

import fcntl
import json
import math
import os
import shutil
from collections.abc import Callable
from datetime import datetime, timezone

import numpy as np

from capture import depth_frames
from capture.avi import AviWriter, read_header, repair
from capture.clip_file import META, VIDEO
from capture.depth_frames import DepthWriter
from capture.durable import fsync_dir, write_json

PREFIX = ".recording-"
_PLAN, _TIMES, _LOCK = "partial.json", "timestamps.txt", "lock"


class PartialClip:
    """An open recording folder. ``open_file`` opens the video and the depth files; tests pass
    one that fills up. ``depth=True`` records a depth frame with every video frame."""

    def __init__(self, store: str, name: str, *, width: int, height: int, fps: float,
                 source: str, depth: bool = False, open_file: Callable = open):
        self.store, self.name = store, name
        self.folder = os.path.join(store, PREFIX + name)
        os.mkdir(self.folder)  # fails if another recording of that name is running
        self._lock = open(os.path.join(self.folder, _LOCK), "w")
        fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.plan = dict(name=name, source=source, width=width, height=height, fps=fps,
                         created=datetime.now(timezone.utc).isoformat(timespec="milliseconds"))
        if depth:  # only then: a colour-only plan stays exactly what it was
            self.plan["depth"] = True
        write_json(os.path.join(self.folder, _PLAN), self.plan)
        self._video_file = open_file(os.path.join(self.folder, VIDEO), "wb")
        self._times = open(os.path.join(self.folder, _TIMES), "w")
        self.video = AviWriter(self._video_file, width, height, fps)
        self.depth = DepthWriter(self.folder, open_file=open_file) if depth else None
        self.timestamps: list[float] = []

    def append(self, jpeg: bytes, timestamp: float, depth_png: bytes | None = None) -> None:
        """One frame: its JPEG, and its depth PNG when the recording has depth."""
        if (depth_png is None) != (self.depth is None):
            raise ValueError("a recording with depth needs a depth frame with every frame, "
                             "and one without takes none")
        self.video.add(jpeg)
        self._video_file.flush()
        if self.depth is not None:
            self.depth.add_encoded(depth_png)
        self.timestamps.append(timestamp)
        self._times.write(f"{timestamp!r}\n")
        self._times.flush()

    def sync(self) -> None:
        self.video.sync()
        if self.depth is not None:
            self.depth.sync()
        self._times.flush()
        os.fsync(self._times.fileno())

    def commit(self, final_name: str) -> str:
        """Finish the video (its index, synced) and the depth (synced), write meta.json, and
        rename the folder to ``final_name``."""
        self.video.close()
        if self.depth is not None:
            self.depth.sync()
        self._close_files()
        folder = _finalize(self.folder, self.plan, self.timestamps, recovered=False)
        return _publish(folder, self.store, final_name)

    def release(self) -> None:
        """Close the files and the lock, leaving the folder for :func:`recover` (after errors)."""
        for f in (self._video_file, self._times):
            try:
                f.close()
            except OSError:
                pass  # a full disk can fail the last flush; recover() copes with any tail
        self._lock.close()

    def discard(self) -> None:
        self.release()
        shutil.rmtree(self.folder, ignore_errors=True)

    def _close_files(self) -> None:
        self._video_file.close()
        self._times.close()  # kept until meta.json is written: recover() needs one of the two
        self._lock.close()


def _finalize(folder: str, plan: dict, timestamps: list[float], *, recovered: bool) -> str:
    t0 = timestamps[0] if timestamps else 0.0
    meta = dict(plan, frames=len(timestamps), video=VIDEO, codec="MJPG", recovered=recovered,
                timestamps=[round(t - t0, 6) for t in timestamps])
    if meta.pop("depth", False):
        meta["depth"] = dict(units=depth_frames.UNITS, frames=len(timestamps))
    write_json(os.path.join(folder, META), meta)
    drop_leftovers(folder)
    return folder


def drop_leftovers(folder: str) -> list[str]:
    """Remove the recording's side files (its lock, partial.json, timestamps) from a folder
    whose meta.json is written: they say nothing meta.json does not, and a crash between
    writing meta.json and removing them would otherwise publish them with the clip. Returns
    the names removed."""
    removed = []
    for leftover in (_PLAN, _LOCK, _TIMES):
        try:
            os.remove(os.path.join(folder, leftover))
            removed.append(leftover)
        except FileNotFoundError:
            pass
    return removed


def _publish(folder: str, store: str, name: str) -> str:
    """Rename ``folder`` to a free name in ``store`` (NAME, NAME-2, ...); return the name."""
    candidate, n = name, 1
    while True:
        try:
            os.rename(folder, os.path.join(store, candidate))  # atomic; fails if taken
            break
        except OSError:
            if not os.path.exists(os.path.join(store, candidate)):
                raise
            n += 1
            candidate = f"{name}-{n}"
    fsync_dir(store)
    return candidate


def _finished_meta(folder: str) -> dict | None:
    """meta.json of a recording that was finished but not yet renamed, if it is whole."""
    try:
        with open(os.path.join(folder, META)) as f:
            meta = json.load(f)
        whole = (isinstance(meta["name"], str) and int(meta["frames"]) > 0
                 and len(meta["timestamps"]) == int(meta["frames"])
                 and os.path.isfile(os.path.join(folder, VIDEO)))
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return meta if whole else None


def is_locked(folder: str) -> bool:
    """True while the recording process that owns ``folder`` is alive."""
    try:
        with open(os.path.join(folder, _LOCK), "a") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
    except FileNotFoundError:
        pass
    return False


def _plan(folder: str) -> dict:
    """What the recording is: its partial.json, or, when that is lost or garbled, the video's
    own header (size and rate) with the name from the folder."""
    try:
        with open(os.path.join(folder, _PLAN)) as f:
            plan = json.load(f)
        if all(isinstance(plan.get(k), (int, float)) for k in ("width", "height", "fps")) \
                and all(isinstance(plan.get(k), str) for k in ("name", "source", "created")):
            return plan
    except (ValueError, AttributeError, FileNotFoundError):
        pass  # read the header instead
    header = read_header(os.path.join(folder, VIDEO))
    if header is None:
        raise ValueError(f"neither {_PLAN} nor the video header says what was recorded")
    try:
        started = os.path.getmtime(os.path.join(folder, _LOCK))  # made as the recording began
    except FileNotFoundError:
        started = os.path.getmtime(folder)
    width, height, fps = header
    return dict(name=os.path.basename(folder)[len(PREFIX):], source="unknown", width=width,
                height=height, fps=fps, created=datetime.fromtimestamp(
                    started, timezone.utc).isoformat(timespec="milliseconds"))


def _timestamps(folder: str, fps: float) -> list[float]:
    """One timestamp per frame synced, from timestamps.txt, keeping the good part of a damaged
    file: a torn last line and a garbled tail (power loss leaves both) are dropped; a garbled
    line between good ones is interpolated from its neighbours (its frame is in the video)."""
    with open(os.path.join(folder, _TIMES), "rb") as f:
        lines = f.read().split(b"\n")[:-1]  # a last line without newline is cut off
    times: list[float | None] = []
    for line in lines:
        try:
            value = float(line)
        except ValueError:
            value = None
        times.append(value if value is not None and math.isfinite(value) else None)
    while times and times[-1] is None:
        times.pop()
    known = [i for i, t in enumerate(times) if t is not None]
    if len(known) == len(times):
        return times
    first = known[0]  # a lead of garbled lines counts back from the first good one at fps
    lead = [times[first] - (first - i) / fps for i in range(first)]
    return lead + [float(t) for t in np.interp(range(first, len(times)), known,
                                                [times[i] for i in known])]


def at_fps(timestamps: list[float], frames: int, fps: float) -> list[float]:
    """``frames`` timestamps: the known ones, then on at ``fps`` for frames written after the
    last timestamp line (or from 0 when none was readable)."""
    known = timestamps[:frames]
    last = known[-1] if known else -1.0 / fps
    return known + [last + (k + 1) / fps for k in range(frames - len(known))]


def recover(folder: str, store: str) -> tuple[str | None, str]:
    """Turn the dead recording in ``folder`` into a whole clip, or remove it when it holds no
    complete frame. A write that fails while finishing it (a full disk) leaves the folder as
    it is, to be finished by a later recovery; nothing synced is ever deleted.

    Returns (clip name or None, what happened, for the log).
    """
    try:
        finished = _finished_meta(folder)
        if finished is not None:  # died between writing meta.json and the rename: only publish
            drop_leftovers(folder)
            name = _publish(folder, store, finished["name"])
            return name, (f"published finished recording as clip {name!r} "
                          f"({finished['frames']} frames)")
        if not os.path.isfile(os.path.join(folder, VIDEO)):
            shutil.rmtree(folder, ignore_errors=True)
            return None, f"removed partial recording {folder}: no video was written"
        plan = _plan(folder)
        try:
            timestamps = _timestamps(folder, plan["fps"])
        except FileNotFoundError:
            timestamps = []
        # every whole frame is kept: the video is synced before its timestamps, and a lost or
        # garbled timestamps file must not cost the frames themselves; with depth, a frame is
        # whole when both its picture and its depth are, so the longer of the two is cut
        has_depth = plan.get("depth") or os.path.isdir(depth_frames.depth_folder(folder))
        limit = depth_frames.whole_count(folder) if has_depth else math.inf
        kept = repair(os.path.join(folder, VIDEO), plan["width"], plan["height"],
                      plan["fps"], limit)
        if has_depth:
            depth_frames.trim(folder, kept)
            plan = dict(plan, depth=True)
        if not kept:
            shutil.rmtree(folder, ignore_errors=True)
            return None, f"removed partial recording {folder}: no complete frame"
        _finalize(folder, plan, at_fps(timestamps, kept, plan["fps"]), recovered=True)
        name = _publish(folder, store, plan["name"])
    except ValueError as exc:
        shutil.rmtree(folder, ignore_errors=True)
        return None, f"removed unrecoverable partial recording {folder} ({exc})"
    except OSError as exc:
        return None, (f"kept partial recording {folder} to finish later, when it can be "
                      f"written ({exc})")
    return name, f"recovered interrupted recording as clip {name!r} ({kept} frames)"
