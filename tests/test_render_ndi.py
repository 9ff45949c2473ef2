"""The NDI output: the readback ring, the send that never waits, and a real NDI receiver on
loopback getting the renderer's frames (cyndilib's bundled runtime; the runtime is told to ask
127.0.0.1 for sources, tests/ndi/, as the machine has no mDNS daemon)."""
from __future__ import annotations

import os
import threading
import uuid
from pathlib import Path

import cv2
import numpy as np
import pytest

os.environ["NDI_CONFIG_DIR"] = str(Path(__file__).with_name("ndi"))  # before libndi loads

from render import RegionLayer  # noqa: E402
from render.ndi import NdiOutput, NdiUnavailable  # noqa: E402
from render.readback import PboRing  # noqa: E402
from render_helpers import make_renderer, smooth_noise  # noqa: E402 (gl fixture: conftest)

W, H = 96, 64


def frames(n: int) -> dict:
    return {("c", i): smooth_noise(H, W, seed=i, blur=4.0) for i in range(n)}


def test_the_ring_hands_out_each_frame_delay_frames_later_in_order(gl):
    ctx = gl.ctx
    texture = ctx.texture((W, H), 4)
    fbo = ctx.framebuffer(color_attachments=[texture])
    for delay in (1, 2):
        ring = PboRing(ctx, (W, H), delay)
        out, got = np.empty(W * H * 4, np.uint8), []
        for k in range(6):
            texture.write(np.full((H, W, 4), 10 * k, np.uint8).tobytes())
            if ring.push(fbo, out):
                got.append(int(out[0]))
                assert (out == out[0]).all()
        assert got == [10 * k for k in range(6 - delay)]
        ring.release()
    fbo.release()
    texture.release()


class StalledNetwork:
    """A binding whose first send blocks until released: the network stops."""

    def __init__(self):
        self.entered, self.release = threading.Event(), threading.Event()
        self.received: list[np.ndarray] = []
        self.lock = threading.Lock()

    def send(self, frame):
        self.entered.set()
        self.release.wait(30)
        with self.lock:
            self.received.append(frame.copy())

    def close(self):
        self.release.set()


def test_a_stalled_network_never_holds_the_show(gl):
    source = frames(40)
    renderer = make_renderer(gl, source, (W, H))
    network = StalledNetwork()
    out = NdiOutput(gl, (W, H), 30.0, sender=network)
    try:
        for k in range(40):  # every write returns while the first send is stuck
            renderer.draw([RegionLayer(0, ("c", k))])
            out.write(renderer)
        # the sending thread takes the first frame when it runs: wait for it, not for time
        assert network.entered.wait(30) and not network.received
        assert out.frames == 40 and out.skipped >= 36  # replaced in the mailbox, not queued
        last = cv2.cvtColor(renderer.read(), cv2.COLOR_BGR2RGBA)
        renderer.draw([RegionLayer(0, ("c", 39))])
        out.write(renderer)  # hands frame 39 (the ring's delay is one frame) to the mailbox
        network.release.set()
        pause = threading.Event()
        for _ in range(3000):  # wait (at most 30 s) for the two sends
            with network.lock:
                if len(network.received) == 2:
                    break
            pause.wait(0.01)
        assert len(network.received) == 2
        # the first frame that got stuck, then the newest: nothing in between was queued up
        assert np.array_equal(network.received[-1].reshape(H, W, 4)[..., :3], last[..., :3])
    finally:
        out.close()
        renderer.release()


class Recorder:
    """A binding that keeps what it is sent."""

    def __init__(self):
        self.frames = []

    def send(self, frame):
        self.frames.append(frame.copy())

    def close(self):
        pass


class PresentOnly:
    """A picture that can only present itself (as the sprite pond's canvas)."""

    def __init__(self, renderer):
        self.present = renderer.present


@pytest.mark.parametrize("size", [(W, H), (2 * W, H)])
def test_the_frame_sent_is_the_rendered_picture(gl, size):
    """Read from the renderer's texture, or presented (letterboxed where the size differs):
    the bytes handed to the binding are the picture, row 0 on top, as RGBX."""
    source = frames(3)
    renderer = make_renderer(gl, source, (W, H))
    for picture in (renderer, PresentOnly(renderer)):
        sink = Recorder()
        out = NdiOutput(gl, size, 30.0, sender=sink)
        try:
            expected = []
            for k in range(3):
                renderer.draw([RegionLayer(0, ("c", k))])
                expected.append(renderer.read())
                out.write(picture)
            out.write(picture)  # the ring's one frame of delay: frame 2 goes out now
            pause = threading.Event()
            for _ in range(3000):  # until each of the 3 frames handed over is sent or skipped
                if out.sent + out.skipped == 3:
                    break
                pause.wait(0.01)
            sent = [f.reshape(size[1], size[0], 4) for f in sink.frames]
        finally:
            out.close()
        x0 = (size[0] - W) // 2  # the letterbox's bars either side
        assert len(sent) >= 1
        assert np.array_equal(cv2.cvtColor(sent[-1][:, x0:x0 + W], cv2.COLOR_RGBA2BGR),
                              expected[-1])
        assert (sent[-1][:, :x0, :3] == 0).all()
    renderer.release()


def test_a_missing_ndi_binding_is_one_clear_error(monkeypatch, gl):
    import sys
    monkeypatch.setitem(sys.modules, "cyndilib.sender", None)  # as if not installed
    with pytest.raises(NdiUnavailable, match="the NDI binding cannot load .*pip install "
                                                    "cyndilib"):
        NdiOutput(gl, (W, H), 30.0)


def _receiver(name: str):
    from cyndilib.finder import Finder
    from cyndilib.receiver import Receiver
    from cyndilib.video_frame import VideoRecvFrame
    from cyndilib.wrapper.ndi_recv import RecvBandwidth, RecvColorFormat
    finder = Finder()
    finder.open()
    found = None
    for _ in range(100):  # each wait returns as soon as the sources change
        finder.wait_for_sources(0.1)
        found = next((s for s in finder.get_source_names() if s.endswith(f"({name})")), None)
        if found:
            break
    assert found, f"no NDI source {name!r} among {finder.get_source_names()}"
    receiver = Receiver(color_format=RecvColorFormat.RGBX_RGBA, bandwidth=RecvBandwidth.highest)
    video = VideoRecvFrame()
    receiver.set_video_frame(video)
    receiver.set_source(finder.get_source(found))
    return finder, receiver, video


def test_a_receiver_on_loopback_gets_the_rendered_frames(gl):
    pytest.importorskip("cyndilib")
    from cyndilib.receiver import ReceiveFrameType
    n = 12
    source = frames(n)
    renderer = make_renderer(gl, source, (W, H))
    name = f"vt-test-{uuid.uuid4().hex[:8]}"
    out = NdiOutput(gl, (W, H), 30.0, name=name)
    finder, receiver, video = _receiver(name)
    expected = []
    got = []
    try:
        for k in range(n):
            renderer.draw([RegionLayer(0, ("c", k))])
            expected.append(cv2.cvtColor(renderer.read(), cv2.COLOR_BGR2RGB).astype(int))
            for _ in range(1000):  # write the frame again until the receiver has it
                out.write(renderer)
                if receiver.receive(ReceiveFrameType.recv_video, 20) & ReceiveFrameType.recv_video:
                    data = np.empty(video.get_data_size(), np.uint8)
                    video.fill_p_data(data)
                    got.append(data.reshape(H, W, 4)[..., :3].astype(int))
                    errors = [np.abs(got[-1] - e).mean() for e in expected]
                    if int(np.argmin(errors)) == k:
                        break
            else:
                raise AssertionError(f"frame {k} never arrived")
    finally:
        receiver.disconnect()
        finder.close()
        out.close()
        renderer.release()
    assert (video.xres, video.yres) == (W, H)
    matched = []
    for image in got:  # every frame received is one of the renderer's, within NDI's codec
        errors = [np.abs(image - e).mean() for e in expected]
        best = int(np.argmin(errors))
        # NDI's codec (SpeedHQ, 4:2:2) is lossy even on loopback: about 3 levels on average
        # here, from the halved chroma; frames of this noise differ from each other by 35
        assert errors[best] < 5.0 and np.percentile(np.abs(image - expected[best]), 99) <= 20
        assert sorted(errors)[1] > 5 * errors[best]  # clearly that frame, not a neighbour
        matched.append(best)
    assert matched == sorted(matched) and set(matched) == set(range(n))
