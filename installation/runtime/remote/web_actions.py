"""Actions from the technician's page and from OSC, carried out by the gallery's main loop.

The server and the OSC reader run on their own threads; what is on screen belongs to the main
loop alone. So an action crosses over as a message: :meth:`Controls.submit` puts it in a bounded
queue and returns a future, the loop drains the queue once per tick without waiting
(:meth:`GalleryActions.run_pending`) and sets the future's answer, which the page shows. A full
queue (a flood of requests) is refused at once rather than growing.

Each action checks the state first and answers :class:`ActionError` (an HTTP status and a
sentence) when it cannot be done: a clip name the library would never list, a clip that is not
there, a recording already running, a pause while paused.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import queue
import threading
from collections.abc import Mapping
from concurrent.futures import Future

from capture.clip_file import ClipError
from capture.library import check_name

log = logging.getLogger(__name__)

PREVIEW_FPS = 5.0  # output frames handed to the board a second, while somebody watches
QUEUE_SIZE = 64  # actions waiting for the loop; one tick drains them all
PINS_FILE = ".pinned.json"  # in the store; hidden, so the library never takes it for a clip
NO_OTHER_CLIP = ("no other clip is ready yet; the library's next clip is still being prepared "
                 "(or there is none): ask again once the page lists another as ready")


class ActionError(Exception):
    """An action refused: ``status`` is the HTTP answer (400 bad input, 404 no such clip,
    409 not in this state, 503 nothing to carry it out)."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


class Controls:
    """The queue between the threads that receive actions and the loop that does them."""

    def __init__(self, size: int = QUEUE_SIZE):
        self._queue: queue.Queue = queue.Queue(size)
        self.attached = False  # True while a gallery loop drains the queue

    def submit(self, action: str, **args: object) -> Future:
        """Queue ``action``; the future's result is the loop's answer (a dict), or
        :class:`ActionError`."""
        future: Future = Future()
        if not self.attached:
            future.set_exception(ActionError(503, "the installation is not running (starting "
                                                  "or stopping); try again in a moment"))
            return future
        try:
            self._queue.put_nowait((action, args, future))
        except queue.Full:
            future.set_exception(ActionError(503, f"{QUEUE_SIZE} actions are already waiting; "
                                                  "try again in a moment"))
        return future

    def drain(self) -> list[tuple[str, dict, Future]]:
        items = []
        while True:
            try:
                items.append(self._queue.get_nowait())
            except queue.Empty:
                return items

    def detach(self) -> None:
        """The loop has stopped: whatever still waits is answered, not left hanging."""
        self.attached = False
        for _, _, future in self.drain():
            if future.set_running_or_notify_cancel():
                future.set_exception(ActionError(503, "the installation stopped"))


class Pins:
    """Clips the technician pinned: retention never removes them, delete refuses them. Kept in
    the store beside the clips, so a pin survives a restart."""

    def __init__(self, root: str):
        self.path = os.path.join(root, PINS_FILE)
        try:
            with open(self.path) as f:
                names = json.load(f)
            if not isinstance(names, list):
                raise ValueError("not a list of names")
            self.names = {n for n in names if isinstance(n, str)}
        except FileNotFoundError:
            self.names = set()
        except (OSError, ValueError) as exc:
            log.warning("pinned clips: %s unreadable (%s); starting with none pinned",
                        self.path, exc)
            self.names = set()

    def set(self, name: str, on: bool) -> None:
        changed = set(self.names)
        (changed.add if on else changed.discard)(name)
        tmp = self.path + ".tmp"
        with open(tmp, "w") as f:
            json.dump(sorted(changed), f)
        os.replace(tmp, self.path)  # a crash leaves the old list or the new one, never half
        self.names = changed


class PreviewTap:
    """The loop's side of the preview: after a frame is written, and only while the board says
    somebody asked for the picture lately, at most :data:`PREVIEW_FPS` times a second, read
    the output back and hand it to the board; the server scales and encodes it on its own
    threads (the loop pays the read-back alone, about a millisecond at 1920x1080)."""

    def __init__(self, board, clock):
        self.board, self.clock = board, clock
        self._next = -1e9

    def offer(self, renderer) -> None:
        now = self.clock()
        if now < self._next or not self.board.preview_wanted():
            return
        self._next = now + 1.0 / PREVIEW_FPS
        self.board.set_preview(renderer.read())  # a new array each read: the board keeps it


def config_for_page(cfg) -> dict:
    """The config as loaded, for the page to show; the status token left out."""
    data = json.loads(json.dumps(cfg.model_dump(warnings=False), default=_plain))
    if data.get("status", {}).get("token"):
        data["status"]["token"] = "(set)"
    return data


def _plain(value: object) -> object:
    """What JSON cannot say itself: a mapping proxy or dataclass (the controller mapping), a
    path or a time of day."""
    if dataclasses.is_dataclass(value):
        return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return dict(value)
    return str(value)


def clip_name(name: object) -> str:
    """A name the library could list, or 400."""
    if not isinstance(name, str):
        raise ActionError(400, "a clip name is a string")
    try:
        check_name(name)
    except ClipError as exc:
        raise ActionError(400, str(exc)) from None
    return name


class GalleryActions:
    """Carries out queued actions on a running :class:`installation.runtime.gallery.Gallery`
    (its playback methods and state; only ever on its main loop)."""

    def __init__(self, gallery, controls: Controls, library_root: str):
        self.gallery = gallery
        self.controls = controls
        self.pins = Pins(library_root)
        self._current: Future | None = None
        self.publish()
        controls.attached = True

    def publish(self) -> None:
        """What the actions changed, for the page at once (not at the next report)."""
        g = self.gallery
        g.board.set_info(paused=g.paused, attract=g.attract, pinned=sorted(self.pins.names))

    def run_pending(self, now: float) -> None:
        for action, args, future in self.controls.drain():
            if not future.set_running_or_notify_cancel():
                continue
            self._current = future  # for an action that answers from another thread
            answer, error = None, None
            try:
                answer = getattr(self, f"do_{action}")(now, **args)
            except ActionError as exc:
                error = exc
            except Exception as exc:  # noqa: BLE001 - a failed action must not stop the picture
                log.exception("action %s failed: %s", action, exc, extra={"part": "web"})
                error = ActionError(500, f"{action} failed: {exc}")
            # the board shows the action's effect before its answer goes out: a client that
            # reads the state right after an answer never sees the state from before it
            self.publish()
            if error is not None:
                future.set_exception(error)
            elif answer is not None:  # None: a worker thread answers (a deletion)
                future.set_result(answer)

    # --- playback ----------------------------------------------------------------------------
    def _open(self) -> None:
        if not self.gallery._open:
            raise ActionError(409, "the gallery is closed by its schedule; nothing plays now")

    def _on_screen(self) -> dict:
        show = self.gallery.show
        return {"clip": show.clip_id if show else None}

    def do_next(self, now: float) -> dict:
        """Another clip, whatever put this one on screen; 409 where none is ready (the only
        prepared clip is playing, or the library's clips are still being prepared), never an
        answer of "done" for a picture that did not change."""
        self._open()
        g = self.gallery
        before = g.show
        g._next_attract(now, avoid=before.clip_id if before else None)
        if g.show is before:
            raise ActionError(409, NO_OTHER_CLIP)
        return self._on_screen()

    def do_play(self, now: float, name: object) -> dict:
        self._open()
        name = clip_name(name)
        clip = next((c for c in self.gallery.parts.catalog.ready() if c.clip_id == name), None)
        if clip is None:
            if name not in self._library_names():
                raise ActionError(404, f"no clip named {name!r} in the library")
            raise ActionError(409, f"clip {name!r} is not prepared yet; wait for the analysis")
        g = self.gallery
        g._play(clip, clip.show(g.settings, seed=g.frames_drawn), now)
        return self._on_screen()

    def do_record(self, now: float) -> dict:
        self._open()
        cam = self.gallery.parts.camera
        if cam.recording:
            raise ActionError(409, "a recording is already running")
        if not cam.connected:
            raise ActionError(409, "the camera is not connected")
        if cam.disk_full:
            raise ActionError(409, "the clip store's disk is full")
        self.gallery.visitor.last_recording = now  # the visitors' cooldown counts from here too
        log.info("recording requested (page or OSC)")
        cam.request_recording()
        return {"recording": True}

    def do_pause(self, now: float) -> dict:
        if self.gallery.paused:
            raise ActionError(409, "already paused")
        self.gallery.paused = True
        log.info("playback paused")
        return {"paused": True}

    def do_resume(self, now: float) -> dict:
        if not self.gallery.paused:
            raise ActionError(409, "not paused")
        self.gallery.paused = False
        log.info("playback resumed")
        return {"paused": False}

    def do_attract(self, now: float, on: object) -> dict:
        if not isinstance(on, bool):
            raise ActionError(400, 'attract takes {"on": true} or {"on": false}')
        self.gallery.attract = on
        log.info("attract rotation %s", "on" if on else "off")
        return {"attract": on}

    def do_midi_learn(self, now: float, target: object) -> dict:
        """The next control moved on the MIDI controller is mapped to ``target`` and stored
        in the config file's ``[midi.map]``."""
        midi = self.gallery.parts.midi
        if midi is None:
            raise ActionError(409, 'no MIDI controller: [midi] port is "none"; set it to '
                                   '"auto" or a port\'s name')
        try:
            midi.learn(str(target))
        except ValueError as exc:
            raise ActionError(400, str(exc)) from None
        return {"learning": target, "then": "move the control on the MIDI controller"}

    # --- the library -------------------------------------------------------------------------
    def _library_names(self) -> set[str]:
        return self.gallery.parts.library.names()

    def _existing(self, name: object) -> str:
        name = clip_name(name)
        if name not in self._library_names():
            raise ActionError(404, f"no clip named {name!r} in the library")
        return name

    def do_pin(self, now: float, name: object, on: object = True) -> dict:
        name = self._existing(name)
        if not isinstance(on, bool):
            raise ActionError(400, 'pin takes {"on": true} or {"on": false}')
        self.pins.set(name, on)
        return {"clip": name, "pinned": on}

    def do_delete(self, now: float, name: object) -> None:
        """Moves off the clip if it is on screen (a cut: a crossfade would still read it), then
        deletes it on a worker thread (the store's lock is the retention's too). A recording
        is written in a hidden folder and published whole, so a name that can be listed is
        never being written: the hidden ones are refused as names (400)."""
        name = self._existing(name)
        g = self.gallery
        if name in self.pins.names:
            raise ActionError(409, f"clip {name!r} is pinned; unpin it first")
        self._move_off(name, now)
        g.parts.catalog.forget([name])
        future = self._current

        def remove() -> None:
            try:
                g.parts.keeper.remove(name)
            except (OSError, ClipError) as exc:
                future.set_exception(ActionError(409, f"clip {name!r} could not be deleted: {exc}"))
                return
            log.info("clip %s deleted from the page", name)
            future.set_result({"deleted": name, **self._on_screen()})

        threading.Thread(target=remove, name="delete-clip", daemon=True).start()
        return None

    def _move_off(self, clip_id: str, now: float) -> None:
        """Nothing of ``clip_id`` stays on screen or open (it is about to be deleted): the next
        clip cuts in (a crossfade would still read the old one), or black without another."""
        g = self.gallery
        if g.fade is not None and clip_id in (g.fade.old.clip_id, g.show.clip_id):
            g.fade = None
            g._set_masks(g.show)
        if g.show is not None and g.show.clip_id == clip_id:
            g._next_attract(now, avoid=clip_id)
            g.fade = None
            if g.show.clip_id == clip_id:  # no other clip to move to
                g.show = g.show_clip = None
                g.board.update(clip=None, regions=[])
            else:
                g._set_masks(g.show)
        if g.paused:  # the held frame must not be the deleted clip's
            g._last_drawn = g._layers()
        g._drop_unused_stores()
