"""Faults in a running installation: the camera stalls and then vanishes, the controller is
unplugged, a corrupt clip sits in the library, the config is wrong. The picture keeps playing,
the parts restart, nothing already recorded is lost."""
from __future__ import annotations

import json
import os
import time

import cv2
import numpy as np
import pytest

import installation.runtime.parts.camera as camera_module
from capture import ClipLibrary, Recorder, load_clip
from capture.v4l2 import V4L2Source
from helpers import run_cli
from installation.controllers import open_controller
from installation.runtime.gallery import Gallery
from runtime_helpers import Played, controller_recording, gallery_config

# the faulty camera, the parts and the display all run on the wall clock
pytestmark = pytest.mark.realtime

STALL_AT, VANISH_AT = 3.0, 6.0
UNPLUG = (4.0, 7.0)
SECONDS = 14.0


class FaultyCamera:
    """A V4L2 device at the lowest level (what cv2.VideoCapture would be): frames until
    STALL_AT, then read() hangs, then at VANISH_AT the device node disappears."""

    def __init__(self, frames: list[np.ndarray], node: str, start: float):
        self.frames, self.node, self.start = frames, node, start
        self.k = 0

    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def factory(self, path, api):
        camera = self

        class Capture:
            def isOpened(self):
                return camera.elapsed() < VANISH_AT

            def set(self, prop, value):
                return True

            def get(self, prop):
                h, w = camera.frames[0].shape[:2]
                return {cv2.CAP_PROP_FRAME_WIDTH: w, cv2.CAP_PROP_FRAME_HEIGHT: h,
                        cv2.CAP_PROP_FPS: 30.0,
                        cv2.CAP_PROP_FOURCC: cv2.VideoWriter_fourcc(*"MJPG")}.get(prop, 0.0)

            def read(self):
                t = camera.elapsed()
                if t >= VANISH_AT:
                    if os.path.exists(camera.node):
                        os.remove(camera.node)  # unplugged: the node goes away
                    return False, None
                if t >= STALL_AT:
                    time.sleep(VANISH_AT - t + 0.5)  # a hung read, as V4L2 does on unplug
                    return False, None
                time.sleep(1 / 30)  # a 30 fps camera's frame period: the stimulus
                camera.k += 1
                return True, camera.frames[camera.k % len(camera.frames)].copy()

            def release(self):
                pass

        return Capture()


def seed_library(store, clip_path) -> str:
    """A good clip recorded through the real recorder, plus two damaged folders."""
    lib = ClipLibrary(str(store))
    frames = load_clip(str(clip_path)).frames
    rec = Recorder(lib).start("good", fps=30.0, size=(frames.shape[2], frames.shape[1]),
                              source="test")
    for f in frames:
        rec.write(f)
    rec.finish()
    bad = store / "corrupt"
    bad.mkdir()
    (bad / "video.avi").write_bytes(b"RIFF not really a video")
    meta = json.loads((store / "good" / "meta.json").read_text())
    (bad / "meta.json").write_text(json.dumps(meta))
    (store / "no-meta").mkdir()
    (store / "no-meta" / "video.avi").write_bytes(b"\0" * 100)
    return "good"


@pytest.fixture(scope="module")
def faulty_run(tmp_path_factory, fixture_clips):
    tmp = tmp_path_factory.mktemp("faults")
    store = tmp / "library"
    store.mkdir()
    seed_library(store, fixture_clips["pendulum"])
    good_bytes = (store / "good" / "video.avi").read_bytes()
    node = tmp / "video7"
    node.write_bytes(b"")
    start = time.monotonic()
    cam = FaultyCamera(list(load_clip(str(fixture_clips["back_and_forth"])).frames), str(node),
                       start)

    def open_faulty(spec, **options):
        return V4L2Source(str(node), capture_factory=cam.factory, stall_timeout=1.0,
                          backoff_initial=0.2, backoff_max=0.5, **options).open()

    patch = pytest.MonkeyPatch()
    patch.setattr(camera_module, "open_source", open_faulty)
    rec = controller_recording(tmp / "stick.jsonl", SECONDS, lambda t: {"X": 255})
    controller = open_controller(f"replay:{rec}", unplug=[UNPLUG])
    cfg = gallery_config(tmp, f"v4l2:{node}",
                         recording='seconds = 4\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                                   'cooldown_seconds = 600',
                         attract="clip_seconds = 5\ncrossfade_seconds = 0.5\nidle_seconds = 2")
    played = Played()
    states = []

    def on_frame(g):
        played(g)
        states.append((time.monotonic() - start, g.parts.controller.connected,
                       g.board.snapshot()["devices"].get("camera", {}).get("state")))

    gallery = Gallery(cfg, seconds=SECONDS, controller=controller, on_frame=on_frame)
    try:
        assert gallery.run() == 0
    finally:
        patch.undo()
    return store, gallery, played, states, good_bytes


def test_the_picture_never_stops(faulty_run):
    _, gallery, played, _, _ = faulty_run
    times = np.array([t for t, _, _ in played.rows])
    assert times[-1] > SECONDS - 1
    # the hung read lasts 3.5 s; the picture never waits for it (a loaded machine may
    # skip a few frames, never seconds)
    assert np.max(np.diff(times)) < 1.5, "the picture froze"
    after = [cid for t, cid, _ in played.rows if t > VANISH_AT + 1]
    assert all(cid is not None for cid in after), "a lost camera blanked the screen"


def test_the_camera_is_restarted_and_reported(faulty_run):
    _, gallery, _, _, _ = faulty_run
    snap = gallery.board.snapshot()
    assert snap["parts"]["capture"]["restarts"] >= 1
    assert snap["devices"]["camera"]["state"] != "ok"
    assert any("capture" in e["part"] for e in snap["recent_errors"])
    states = faulty_run[3]
    before = [state for t, _, state in states if 1.5 < t < STALL_AT]
    assert before and all(s == "ok" for s in before)
    # the hung reads show as "stalled" or (once the source gives up on them) "disconnected",
    # whichever of the part's deadline and the source's watchdog fires first; never only "ok"
    hung = {state for t, _, state in states if STALL_AT < t < VANISH_AT + 1}
    assert hung & {"stalled", "disconnected"}, hung


def test_nothing_recorded_is_lost(faulty_run):
    store, _, _, _, good_bytes = faulty_run
    lib = ClipLibrary(str(store))
    clips, problems = lib.scan()
    names = {c.name for c in clips}
    assert "good" in names
    assert (store / "good" / "video.avi").read_bytes() == good_bytes
    # the clip being recorded when the camera stalled was kept, whole, as a shorter clip
    visitor = [c for c in clips if c.name != "good"]
    assert len(visitor) == 1 and 0 < visitor[0].frames < 120
    assert len(load_clip(visitor[0].video).frames) == visitor[0].frames
    reported = " ".join(str(p) for p in problems)
    assert "no-meta" in reported  # damaged folders are reported, not listed
    assert "corrupt" not in names or lib.get("corrupt").frames == 0


def test_an_unplugged_controller_only_means_neutral(faulty_run):
    _, _, _, states, _ = faulty_run
    during = [c for t, c, _ in states if UNPLUG[0] + 0.6 < t < UNPLUG[1] - 0.1]
    after = [c for t, c, _ in states if UNPLUG[1] + 2.5 < t]
    assert during and not any(during)
    assert after and all(after)


def test_a_wrong_config_names_the_key(tmp_path):
    bad = tmp_path / "gallery.toml"
    bad.write_text('[display]\noutput = "hologram"\n[camera]\nfps = "fast"\n[nonsense]\nx = 1\n')
    res = run_cli("run", "--config", str(bad))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    for key in ("display.output", "camera.fps", "nonsense"):
        assert key in res.stderr
