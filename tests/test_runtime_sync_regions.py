"""A follower draws with the leader's region masks, never its own: the leader publishes the
8-bit feathered masks its renderer draws with beside the clip in the shared store and names
them in the datagram; the follower's viewport is then the leader's canvas picture cropped, to
the pixel. While the named masks are not readable (not yet copied, a live clip without a
folder) the follower holds its last picture. The leader writes them beside its drawing, never
in the way of it: until they are written its datagrams name the clip and no digest."""
from __future__ import annotations

import logging
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import render
from capture import ClipLibrary, Recorder
from installation.runtime.remote.sync import (
    FollowerInbox,
    FrameLog,
    SyncLeader,
    masks_path,
    read_masks,
)
from installation.runtime.remote.sync_follower import Follower, StoreFrames
from render_helpers import gl  # noqa: F401 - the module's GL context

CANVAS = (320, 120)  # the source is the canvas: pass 2 crops, it does not scale
VIEWPORT = (160, 0, 160, 120)


class Shown:
    """A follower's output: keeps each picture it is given, read back."""

    def __init__(self):
        self.pictures: list[np.ndarray] = []

    def write(self, picture) -> None:
        self.pictures.append(picture.read())


def store_with_clip(root) -> None:
    rng = np.random.default_rng(8)
    rec = Recorder(ClipLibrary(str(root))).start("c", fps=30.0, size=CANVAS, source="test")
    for _ in range(12):  # coarse noise: each frame unlike the others, and MJPEG keeps it
        small = rng.integers(0, 255, (CANVAS[1] // 8, CANVAS[0] // 8, 3)).astype(np.uint8)
        rec.write(np.repeat(np.repeat(small, 8, axis=0), 8, axis=1))
    rec.finish()


def region_masks() -> list[np.ndarray]:
    """A background and a hard-edged disc across the viewports' boundary."""
    yy, xx = np.mgrid[:CANVAS[1], :CANVAS[0]]
    disc = ((xx - 170) ** 2 + (yy - 60) ** 2 < 45 ** 2).astype(np.float32)
    return [np.ones(CANVAS[::-1], np.float32), disc]


LAYERS = [render.RegionLayer(0, ("c", 2)), render.RegionLayer(1, ("c", 9))]


def send_until_named(leader, whole, show, inbox, doc, number):
    """Frames from ``number`` on sent (as a show would, a tick apart) until a datagram names
    the masks by digest, or none (a live clip's); that datagram."""
    deadline = time.monotonic() + 30.0
    while True:
        leader.frame(number, LAYERS, whole, show, None, SimpleNamespace())
        doc = inbox.wait_after(doc, 10.0)
        if doc["masks"] is None or doc["masks"][1] is not None or time.monotonic() > deadline:
            return doc
        number += 1
        time.sleep(0.01)


@contextmanager
def leader_and_follower(gl, root):  # noqa: F811
    """A store holding clip c, a leader sending to a follower on loopback, the leader's whole
    canvas drawn with the feathered masks and the follower's viewport of it: (leader, inbox,
    follower, whole, part, shown, frames, show); all closed after."""
    store_with_clip(root)
    frames = StoreFrames(str(root), CANVAS)
    inbox = FollowerInbox("127.0.0.1:0", [])
    leader = SyncLeader(SimpleNamespace(peers=[f"127.0.0.1:{inbox.address[1]}"],
                                        frame_log=None), CANVAS, str(root))
    show = SimpleNamespace(clip_id="c", jumps=[])
    shown = Shown()
    with (render.Renderer(gl, CANVAS, CANVAS, frame_provider=frames.get) as whole,
          render.Renderer(gl, CANVAS, CANVAS, frame_provider=frames.get,
                          viewport=VIEWPORT) as part):
        follower = Follower(inbox, part, shown, frames, FrameLog(None), lost_seconds=0.5)
        whole.set_regions(region_masks(), feather_px=12.0)
        whole.draw(LAYERS)
        yield leader, inbox, follower, whole, part, shown, frames, show
    leader.close()
    inbox.close()
    frames.close()


def test_the_follower_draws_the_leader_s_feathered_masks(gl, tmp_path, caplog):  # noqa: F811
    root = tmp_path / "library"
    with leader_and_follower(gl, root) as (leader, inbox, follower, whole, part, shown, frames,
                                           show):
        doc = send_until_named(leader, whole, show, inbox, None, 0)  # as a follower gets it
        assert len(str(doc)) < 1000  # the masks go by name, not in it
        clip, digest = doc["masks"]
        path = masks_path(str(root), clip, digest)
        assert clip == "c" and doc["regions"] == 2
        assert [p.name for p in (root / "c").iterdir() if "regions" in p.name] == [
            f"regions-{digest}.npz"]  # whole, no temporary left beside it
        # not readable yet (the store's copy lags): the last picture is held, said once
        hidden = tmp_path / "elsewhere.npz"
        Path(path).rename(hidden)
        with caplog.at_level(logging.WARNING):
            follower.present(doc)
            follower.present(doc)
        assert shown.pictures == [] and part.regions == 1
        assert sum("not readable in the shared store" in r.getMessage()
                   for r in caplog.records) == 1
        hidden.rename(path)
        follower.present(doc)
        assert len(shown.pictures) == 1 and part.regions == 2
        expected = whole.read()[:, VIEWPORT[0]:VIEWPORT[0] + VIEWPORT[2]]
        assert np.array_equal(shown.pictures[0], expected)
        # the feather is the leader's: hard masks would draw another picture
        with render.Renderer(gl, CANVAS, CANVAS, frame_provider=frames.get,
                             viewport=VIEWPORT) as hard:
            hard.set_regions(region_masks())
            hard.draw(LAYERS)
            assert (np.abs(hard.read().astype(int) - expected).max(axis=2) > 20).sum() > 200
        # the same masks again: nothing written, the same name sent
        before = Path(path).stat().st_mtime_ns
        number = doc["f"] + 1
        leader.frame(number, LAYERS, whole, show, None, SimpleNamespace())
        doc = inbox.wait_after(doc, 10.0)
        assert doc["f"] == number and doc["masks"] == [clip, digest]
        assert Path(path).stat().st_mtime_ns == before
        # a live clip has no folder in the store: no masks to name, the follower holds
        whole.set_regions([region_masks()[0], 1 - region_masks()[1]], feather_px=4.0)
        leader.frame(number + 1, LAYERS, whole, SimpleNamespace(clip_id="live", jumps=[]), None,
                     SimpleNamespace())
        doc = inbox.wait_after(doc, 10.0)
        assert doc["f"] == number + 1 and doc["masks"] is None and doc["regions"] == 2
        follower.present(doc)
        assert len(shown.pictures) == 1
    levels = read_masks(str(root), clip, digest)
    assert len(levels) == 2 and levels[0].min() == 1.0 and 0 < levels[1].mean() < 1


def test_a_name_that_is_not_a_published_digest_is_not_looked_up(tmp_path):
    (tmp_path / "c").mkdir()
    np.savez_compressed(tmp_path / "c" / "regions-x.npz", masks=np.ones((1, 4, 4), np.uint8))
    assert read_masks(str(tmp_path), "c", "x") is None  # not a digest: never opened
    assert read_masks(str(tmp_path), "c", "../../etc/passwd") is None
    assert read_masks(str(tmp_path), "c", "0123456789abcdef") is None  # not in the store


def test_the_leader_draws_on_while_its_masks_are_written(gl, tmp_path, monkeypatch,  # noqa: F811
                                                          caplog):
    """A write that takes long (a slow network folder) holds the followers, not the leader."""
    from installation.runtime.remote import sync
    release, writing = threading.Event(), threading.Event()
    write_whole = sync.write_whole

    def slow_write(path, **arrays):
        writing.set()
        assert release.wait(30.0)
        write_whole(path, **arrays)
    monkeypatch.setattr(sync, "write_whole", slow_write)
    with leader_and_follower(gl, tmp_path / "library") as (leader, inbox, follower, whole, _,
                                                           shown, _, show):
        doc = None
        with caplog.at_level(logging.WARNING):
            for number in range(3):  # each sent at once, the write still under way
                leader.frame(number, LAYERS, whole, show, None, SimpleNamespace())
                doc = inbox.wait_after(doc, 10.0)
                assert doc["f"] == number and doc["masks"] == ["c", None]
                follower.present(doc)
        assert writing.wait(30.0)  # the publisher took the write up (its thread may start late)
        assert shown.pictures == [] and not caplog.records
        release.set()
        doc = send_until_named(leader, whole, show, inbox, doc, 3)
        follower.present(doc)
        assert doc["masks"][0] == "c" and len(shown.pictures) == 1
        expected = whole.read()[:, VIEWPORT[0]:VIEWPORT[0] + VIEWPORT[2]]
        assert np.array_equal(shown.pictures[0], expected)
