"""Many projectors, one picture: a leader runtime and its followers in lockstep (``[sync]``).

The leader owns everything that chooses: the camera, the library's clip choice, the
controller, the players and their seeds. Each tick, once its picture is drawn and before its
output shows it, it sends one OSC/UDP datagram to every peer, ``/vt/sync/frame`` with one
JSON string: the frame number, the time it will be shown (the display pacer's next slot) on
the system clock (``time.time()``, which chrony or PTP keeps the same on every machine),
the source size, the renderer's regions, the layers it drew (clip, source frames, weight,
transition), its running flows (:mod:`installation.runtime.remote.sync_flows`: a flow
region's picture is made again on each follower from the leader's plan, seed, frame and bend)
and the events of the tick (the clip on screen, the jumps, the stick).

The regions' masks are too big for a datagram and must not be derived again on the follower
(a region found from motion, or feathered, could round differently): the leader publishes the
masks its renderer draws with (8 bits, feathered) beside the clip in the shared store, as
``CLIP/regions-DIGEST.npz`` (written to a temporary name and renamed whole, once per set of
masks, by a :class:`~installation.runtime.remote.sync_store.Publisher` beside the drawing), and
the datagram names them by clip and digest; until they are written it names the clip with no
digest, and the followers hold their last picture.

A follower does not choose: it draws exactly the layers the leader drew, from the clip files
in the shared store (the library folder, a network mount), in its own viewport of the canvas,
and shows them at the leader's time for them: same clip, same source frames, no analysis of
its own that could round differently. It keeps only the newest datagram, so after a stall it
catches up at once instead of replaying the backlog. When no frame has come for
``lost_seconds`` the leader is lost: the follower holds its last picture (one line in the log)
and goes on at the leader's frame when it returns (another line). A clip the store does not
hold yet (the leader's live recording, kept in its memory until finished) is held over the
same way.

Both sides may write a per-frame log (``[sync] frame_log``, JSON Lines: the leader's frame
number, the time it was presented here, the clip and the source frame each layer shows), from
which the lockstep is measured (tests/test_runtime_sync.py).
"""
from __future__ import annotations

import json
import logging
import os
import socket
import threading
import time

import numpy as np

import render
from installation.errors import UserError
from installation.runtime.config import parse_listen, toml_value
from installation.runtime.remote.sync_flows import LeaderFlows
from installation.runtime.remote.sync_store import (
    DIGEST,
    Publisher,
    content_digest,
    published,
    write_whole,
)

log = logging.getLogger(__name__)
ADDRESS = "/vt/sync/frame"


def masks_path(store: str, clip_id: str, digest: str) -> str:
    """Where a set of masks the leader drew with lies in the shared store."""
    return os.path.join(store, clip_id, f"regions-{digest}.npz")


def publish_masks(store: str, clip_id: str, levels: np.ndarray) -> str | None:
    """Write ``levels`` (uint8 (regions, h, w)) beside ``clip_id`` in ``store`` unless they
    are there; their digest, or None where the store has no folder for the clip (a live
    recording: the followers hold their picture over until it is published anyway)."""
    if not os.path.isdir(os.path.join(store, clip_id)):
        return None
    name = content_digest(levels.tobytes(), repr(levels.shape).encode())
    write_whole(masks_path(store, clip_id, name), masks=levels)
    return name


def read_masks(store: str, clip_id: str, digest: str) -> list[np.ndarray] | None:
    """The masks :func:`publish_masks` wrote, as the floats a renderer takes (None: not in
    the store, or not readable yet)."""
    if not DIGEST.fullmatch(str(digest)):
        return None
    try:
        with np.load(masks_path(store, clip_id, digest)) as data:
            levels = data["masks"]
    except (OSError, KeyError, ValueError):
        return None
    return [level.astype(np.float32) / 255.0 for level in levels]


def layer_doc(layer: render.RegionLayer) -> list:
    pair = layer.flow_pair
    return [layer.region, list(layer.a), list(layer.b) if layer.b else None, layer.weight,
            layer.transition, [list(pair[0]), list(pair[1])] if pair else None, layer.opacity]


def layer_of(doc: list) -> render.RegionLayer:
    region, a, b, weight, transition, pair, opacity = doc
    return render.RegionLayer(int(region), (a[0], int(a[1])),
                              (b[0], int(b[1])) if b else None, float(weight), str(transition),
                              ((pair[0][0], int(pair[0][1])), (pair[1][0], int(pair[1][1])))
                              if pair else None, float(opacity))


class FrameLog:
    """``[sync] frame_log``: one JSON line per presented frame (nothing without a path)."""

    def __init__(self, path):
        self._file = open(path, "w", encoding="utf-8") if path else None

    def write(self, frame: int, layers: list, held: bool = False) -> None:
        if self._file is None:
            return
        row = {"frame": frame, "t": time.time(), "held": held,
               "shown": [[d[0], d[1][0], d[1][1]] for d in layers]}
        self._file.write(json.dumps(row) + "\n")
        self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


class SyncLeader:
    """The leader's sender: :meth:`frame` after each drawn tick (see the module)."""

    def __init__(self, section, size: tuple[int, int], store: str):
        from installation.runtime.remote.osc import OscOutput
        self.size, self.store = size, str(store)
        self.publisher = Publisher()
        self.flows = LeaderFlows(self.store, self.publisher)
        self._levels: np.ndarray | None = None  # the renderer's masks last published
        self._masks: list | None = None  # [clip, digest] of them (None: one all-ones region)
        self._writing = None  # the future of their digest while they are being published
        self.output = OscOutput(list(section.peers))
        self.log = FrameLog(section.frame_log)
        self.session = f"{time.time():.6f}"  # a restarted leader is a new session
        self._sent: tuple[int, list] | None = None

    def frame(self, number: int, layers: list, renderer, show, stick, output,
              flows=None) -> None:
        """Before ``output`` shows frame ``number`` (drawn by ``renderer``, with ``flows``
        running: the gallery's :class:`FlowShows`): send it, due when ``output``'s pacer will
        show it (at once for an output that is not paced)."""
        self._publish(renderer.mask_levels, show)
        docs = [layer_doc(layer) for layer in layers]
        pacer = getattr(output, "pacer", None)
        due = pacer.until_due() if pacer is not None else None
        at = time.time() + (due or 0.0)
        payload = {"s": self.session, "f": number, "t": at, "size": list(self.size),
                   "regions": renderer.regions, "masks": self._masks,
                   "layers": docs, "flows": self.flows.docs(flows) if flows is not None else [],
                   "clip": show.clip_id if show is not None else None,
                   "jumps": [list(j) for j in show.jumps] if show is not None else [],
                   "stick": list(stick) if stick is not None else None}
        self.output.send(ADDRESS, json.dumps(payload, separators=(",", ":")))
        self._sent = (number, docs)

    def _publish(self, levels: np.ndarray, show) -> None:
        if levels is not self._levels:
            self._levels, self._writing = levels, None
            clip = show.clip_id if show is not None else None  # during a fade, the one coming in
            if len(levels) == 1 and levels.min() == 255:
                self._masks = None
            elif clip and os.path.isdir(os.path.join(self.store, clip)):
                self._writing = self.publisher.submit(
                    f"the masks of clip {clip}", lambda: publish_masks(self.store, clip, levels))
                self._masks = [clip, None]  # named once written
            else:  # a live recording's: try again next frame, the clip may be published then
                self._masks, self._levels = None, None
        digest = published(self._writing)
        if digest is not None:
            self._masks, self._writing = [self._masks[0], digest], None

    def presented(self) -> None:
        """The frame last sent is on this runtime's output now: its row of the frame log."""
        if self._sent is not None:
            self.log.write(*self._sent)
            self._sent = None

    def close(self) -> None:
        self.publisher.close()
        self.output.close()
        self.log.close()


class FollowerInbox:
    """A follower's reader thread: keeps the newest frame datagram from an allowed leader."""

    def __init__(self, listen: str, leaders: list[str]):
        host, port = parse_listen(listen)
        self.allow = {parse_listen(p)[0] for p in leaders}
        try:
            self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET,
                                      socket.SOCK_DGRAM)
            self.sock.bind((host, port))
        except OSError as exc:
            raise UserError(f"sync.listen = {toml_value(listen)}: cannot listen there "
                            f"({exc.strerror or exc}); pick a free port of this machine") from None
        self.sock.settimeout(0.2)
        self.newest: dict | None = None
        self.received = self.bad = 0
        self._cond = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._read, name="sync-in", daemon=True)
        self._thread.start()

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()[:2]

    def _read(self) -> None:
        from pythonosc.osc_message import OscMessage
        while not self._stop:
            try:
                data, sender = self.sock.recvfrom(65536)
            except (TimeoutError, socket.timeout):
                continue
            except OSError:
                return
            if self.allow and sender[0] not in self.allow:
                self.bad += 1
                continue
            try:
                message = OscMessage(data)
                doc = json.loads(message.params[0]) if message.address == ADDRESS else None
                frame = int(doc["f"])
            except Exception:  # noqa: BLE001 - whatever arrives, it is counted, never fatal
                self.bad += 1
                continue
            with self._cond:
                newest = self.newest
                if newest is None or doc.get("s") != newest.get("s") or frame > newest["f"]:
                    self.newest = doc
                self.received += 1
                self._cond.notify_all()

    def wait_after(self, last: dict | None, timeout: float) -> dict | None:
        """The newest frame after ``last`` (one of this inbox's, or None), waiting up to
        ``timeout`` seconds; None if none came."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.newest is None or self.newest is last:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)
            return self.newest

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=2)
        self.sock.close()
