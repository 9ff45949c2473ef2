"""A flow region's live picture on a follower: the leader publishes the flow's plan beside the
clip in the shared store and sends each tick the flow's seed, frame and bend; the follower runs
the same flow from them and its viewport is the leader's canvas picture cropped, to the pixel,
also when it joins late or misses datagrams (it skips to the leader's frame: at most a period
advected, the clock walked the same way, so the restarts after are the ones the ticks drew)."""
from __future__ import annotations

import logging
import os
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

import flow_clip
import render
from capture import ClipLibrary, Recorder
from installation.flow.plan import prepare
from installation.flow.playback import FlowControl, FlowRegion
from installation.runtime.frames import FileFrames
from installation.runtime.parts.flow_layers import FlowShows
from installation.runtime.remote.sync import FollowerInbox, FrameLog, SyncLeader
from installation.runtime.remote.sync_flows import plan_path, read_plan
from installation.runtime.remote.sync_follower import Follower, StoreFrames
from render_helpers import gl  # noqa: F401 - the module's GL context
from test_runtime_sync_regions import Shown

SPEC = flow_clip.RiverSpec(frames=60)
SIZE = (SPEC.width, SPEC.height)  # the source is the canvas: the follower's pass crops
VIEWPORT = (96, 0, 96, SPEC.height)
PERIOD = 16  # frames: a late join of 40 frames skips more than a period (ceil(16 * 1.3) + 4)
BENT = SimpleNamespace(vector=(0.0, 1.0), jump_rate=0.5)  # the stick down, the trigger half


@pytest.fixture(scope="module")
def river():
    return flow_clip.make_river(SPEC)


@pytest.fixture(scope="module")
def plan(river):
    return prepare(river, PERIOD, 1.0).plan


@pytest.mark.parametrize("frame", [5, 70])
def test_a_flow_skipped_to_a_frame_draws_what_the_ticks_drew(gl, river, plan,  # noqa: F811
                                                              frame):
    """Near (advected all the way) and far (the clock walked, the last period advected)."""
    bent = FlowControl(speed=1.5, rotation_deg=20.0)
    with (FlowRegion(gl.ctx, river, plan, seed=3) as ticked,
          FlowRegion(gl.ctx, river, plan, seed=3) as skipped):
        for _ in range(frame + 1):
            ticked.tick(bent)
        skipped.skip_to(frame, bent)
        skipped.tick(bent)
        assert skipped.clock.restarts[-1] == ticked.clock.restarts[-1]
        assert np.array_equal(skipped.read(), ticked.read())
        with pytest.raises(ValueError, match="behind"):
            skipped.skip_to(frame - 1)


def test_the_follower_draws_the_leader_s_flow(gl, tmp_path, river, plan, caplog):  # noqa: F811
    root = tmp_path / "library"
    rec = Recorder(ClipLibrary(str(root))).start("river", fps=SPEC.fps, size=SIZE,
                                                 source="test")
    for picture in river:
        rec.write(picture)
    rec.finish()
    store = FileFrames(str(root / "river" / "video.avi"), SIZE)  # the leader's clip store
    frames = StoreFrames(str(root), SIZE)
    inbox = FollowerInbox("127.0.0.1:0", [])
    leader = SyncLeader(SimpleNamespace(peers=[f"127.0.0.1:{inbox.address[1]}"],
                                        frame_log=None), SIZE, str(root))
    show = SimpleNamespace(clip_id="river", jumps=[], flow_plans={1: plan}, flowing={},
                           steering=None, steers=lambda region: True)
    region = cv2.dilate(flow_clip.river_mask(SPEC).astype(np.uint8), np.ones((9, 9), np.uint8))
    shown, flows = Shown(), FlowShows()
    doc, compared, moved = None, 0, []
    with (render.Renderer(gl, SIZE, SIZE, frame_provider=lambda c, i: store.get(i)) as whole,
          render.Renderer(gl, SIZE, SIZE, frame_provider=frames.get,
                          viewport=VIEWPORT) as part):
        follower = Follower(inbox, part, shown, frames, FrameLog(None), lost_seconds=0.5)
        whole.set_regions([np.ones(SIZE[::-1], np.float32), region.astype(np.float32)])
        flows.start(whole, show, store, seed=7)
        for n in range(64):
            show.steering = BENT if n >= 56 else None
            if n == 40:
                leader.publisher.drain()  # the plan, submitted at the first frame, is written
            flows.tick(whole, (show,))
            layers = [render.RegionLayer(0, ("river", n % SPEC.frames)),
                      render.RegionLayer(1, show.flowing[1])]
            whole.draw(layers)
            leader.frame(n, layers, whole, show, None, SimpleNamespace(), flows)
            doc = inbox.wait_after(doc, 10.0)
            assert doc["f"] == n
            if n < 40 or 50 <= n < 53:  # not started yet; then three datagrams missed
                continue
            if n == 40:  # the plan not readable yet (the store's copy lags): held, said once
                (clip, index, serial, digest, seed, at, speed, turn), = doc["flows"]
                assert (clip, index, seed, at, speed, turn) == ("river", 1, 8, 41, 1.0, 0.0)
                path = plan_path(str(root), clip, index, digest)
                Path(path).rename(tmp_path / "elsewhere.npz")
                with caplog.at_level(logging.WARNING):
                    follower.present(doc)
                    follower.present(doc)
                assert shown.pictures == [] and not follower.flows.running
                assert sum("flow plan" in r.getMessage() for r in caplog.records) == 1
                (tmp_path / "elsewhere.npz").rename(path)
            follower.present(doc)
            expected = whole.read()[:, VIEWPORT[0]:VIEWPORT[0] + VIEWPORT[2]]
            assert np.array_equal(shown.pictures[-1], expected), n
            compared += 1
            moved.append(expected)
        assert doc["flows"][0][6:] != [1.0, 0.0]  # the bend went with the last frames
        assert len(follower.flows.running) == 1
        show.flowing.clear()  # the show's flow ends: the follower lets its own go
        flows.release()
        layers = [render.RegionLayer(0, ("river", 3))]
        whole.draw(layers)
        leader.frame(64, layers, whole, show, None, SimpleNamespace(), flows)
        follower.present(inbox.wait_after(doc, 10.0))
        assert follower.flows.running == {}
    assert compared == 21
    inside = flow_clip.river_mask(SPEC)[:, VIEWPORT[0]:VIEWPORT[0] + VIEWPORT[2]]
    steps = [np.abs(b.astype(int) - a)[inside].mean() for a, b in zip(moved, moved[1:])]
    assert min(steps) > 2  # the river flows in the follower's picture
    assert [p.name for p in (root / "river").iterdir() if p.name.startswith("flow-")] == [
        os.path.basename(path)]  # published once, whole
    assert read_plan(str(root), "river", 1, "../../x") is None
    leader.close()
    inbox.close()
    frames.close()
    store.close()
