"""Many projectors in lockstep: a leader and a follower, two runtimes on loopback (two
processes, as on two machines) with a replayed camera and a replayed controller, each showing
its half of a 320x120 canvas. Their per-frame logs show the same source frames for every
output frame, presented within a frame of each other (a 14 s run, not the issue's 60 s: the
suite's time; benchmarks/sync_skew.py runs the long one). Then a follower that loses its
leader holds its last frame and catches up at the leader's newest frame when it returns."""
from __future__ import annotations

import json
import logging
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pythonosc.osc_message_builder import OscMessageBuilder

from capture import ClipLibrary, Recorder, load_clip
from helpers import ROOT
from web_helpers import wait_for
from installation.runtime.config import parse_config
from installation.runtime.sync import ADDRESS, FollowerInbox, FrameLog
from installation.runtime.sync_follower import Follower

FPS = 30.0


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def config_text(tmp: Path, name: str, camera: Path, sync: str, x: int) -> str:
    return f"""
[camera]
source = "replay:{camera}"
fps = 30
[library]
store = "{tmp / 'library'}"
[recording]
trigger = "button"
[display]
output = "video"
size = [160, 120]
path = "{tmp / (name + '.avi')}"
fps = 30
[controller]
device = "replay:{ROOT / 'fixtures' / 'controllers' / 'ds4_right_left.jsonl'}"
[attract]
clip_seconds = 600
idle_seconds = 0.1
[status]
listen = "127.0.0.1:0"
[logging]
path = "{tmp / (name + '.log')}"
[sync]
{sync}
canvas = [320, 120]
viewport = [{x}, 0, 160, 120]
frame_log = "{tmp / (name + '.frames.jsonl')}"
"""


def rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_a_leader_and_a_follower_show_the_same_frames_in_lockstep(tmp_path, fixture_clips):
    clip = load_clip(str(fixture_clips["dead_end"]))
    rec = Recorder(ClipLibrary(str(tmp_path / "library"))).start(
        "dead_end", fps=FPS, size=(clip.frames.shape[2], clip.frames.shape[1]), source="test")
    for frame in clip.frames:
        rec.write(frame)
    rec.finish()
    port = free_port()
    camera = fixture_clips["two_pendulums"]
    (tmp_path / "leader.toml").write_text(config_text(
        tmp_path, "leader", camera, f'role = "leader"\npeers = ["127.0.0.1:{port}"]', 0))
    (tmp_path / "follower.toml").write_text(config_text(
        tmp_path, "follower", camera,
        f'role = "follower"\nlisten = "127.0.0.1:{port}"\npeers = ["127.0.0.1:1"]', 160))
    run = [sys.executable, "-m", "installation.cli", "run", "--config"]
    follower = subprocess.Popen([*run, str(tmp_path / "follower.toml"), "--seconds", "40"],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
    try:
        leader = subprocess.run([*run, str(tmp_path / "leader.toml"), "--seconds", "20"],
                                cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert leader.returncode == 0, leader.stderr[-2000:]
    finally:
        follower.terminate()
        follower.communicate(timeout=30)
    led = {r["frame"]: r for r in rows(tmp_path / "leader.frames.jsonl")}
    shown = [r for r in rows(tmp_path / "follower.frames.jsonl") if not r["held"]]
    # the follower builds its renderer on the leader's first frame (its source size): from
    # the frame after, it keeps pace
    shown = shown[1:]
    steady = [f for f in led if f >= shown[0]["frame"]]
    playing = [f for f in steady if led[f]["shown"]]
    assert len(playing) > 60, "the leader played its library clip"
    assert len(shown) >= 0.95 * len(steady)  # the follower drew (nearly) every frame
    for row in shown:  # the same clip and source frames for every output frame
        assert row["shown"] == led[row["frame"]]["shown"]
    followed = {r["frame"] for r in shown}
    assert len(followed & set(playing)) >= 0.95 * len(playing)
    # each logs when the frame was on its output: the skew is the follower's lag or lead
    skew = np.abs([r["t"] - led[r["frame"]]["t"] for r in shown])
    print(f"frames {len(steady)}, followed {len(shown)}, |skew| median "
          f"{np.median(skew) * 1000:.1f} ms, 99th {np.percentile(skew, 99) * 1000:.1f} ms, "
          f"max {skew.max() * 1000:.1f} ms")
    # within a frame for 99% of frames: this machine's two cores are shared by the suite, and
    # a descheduled process shows as a late frame now and then
    assert np.percentile(skew, 99) <= 1.0 / FPS
    sources = {tuple(s[1:]) for r in shown for s in r["shown"]}
    assert len(sources) > 30  # the frames moved on: a texture played, not a still


class Pictures:
    """A renderer and an output that record what was drawn and written."""

    regions = 1
    source_size = (8, 6)

    def __init__(self):
        self.drawn, self.written = [], 0

    def draw(self, layers):
        self.drawn.append([(layer.a, layer.b) for layer in layers])

    def set_regions(self, masks):
        self.regions = len(masks)

    def write(self, picture):
        self.written += 1


def frame_datagram(session: str, frame: int) -> bytes:
    builder = OscMessageBuilder(ADDRESS)
    builder.add_arg(json.dumps({"s": session, "f": frame, "t": 0.0, "size": [8, 6],
                                "regions": 1, "layers": [[0, ["c", frame % 50], None, 0.0,
                                                          "cut", None, 1.0]]}))
    return builder.build().dgram


def test_a_lost_leader_is_held_over_and_caught_up_with(tmp_path, caplog):
    caplog.set_level(logging.INFO)
    inbox = FollowerInbox("127.0.0.1:0", [])
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pictures = Pictures()
    store = type("Store", (), {"has": lambda self, clip: True})()
    follower = Follower(inbox, pictures, pictures, store, FrameLog(tmp_path / "f.jsonl"),
                        lost_seconds=0.2)
    try:
        for f in range(5):
            sender.sendto(frame_datagram("a", f), inbox.address)
        wait_for(lambda: inbox.received == 5, 30, what="five frames read")
        doc = inbox.wait_after(None, 5.0)
        assert doc["f"] == 4  # the newest only: a follower behind skips the backlog
        follower.present(doc)
        # the leader goes quiet: three turns of holding the last picture, said once
        follower.run(None, lambda: 1.0 if pictures.written < 4 else 0.0)
        assert follower.lost and pictures.written == 1 + 3 and len(pictures.drawn) == 1
        sender.sendto(frame_datagram("a", 44), inbox.address)  # back, 40 frames on
        back = inbox.wait_after(doc, 5.0)
        follower.run(back, lambda: 1.0 if len(pictures.drawn) < 2 else 0.0)
        assert not follower.lost and pictures.drawn[-1] == [(("c", 44), None)]
        sender.sendto(frame_datagram("b", 0), inbox.address)  # a restarted leader: frame 0
        assert inbox.wait_after(back, 5.0)["s"] == "b"
    finally:
        sender.close()
        inbox.close()
    said = [r.getMessage() for r in caplog.records if "sync:" in r.getMessage()]
    assert any("leader is lost" in s for s in said) and any("back at frame 44" in s
                                                               for s in said)
    held = [r for r in rows(tmp_path / "f.jsonl") if r["held"]]
    assert held and all(r["frame"] == 4 for r in held)


def test_an_impossible_viewport_is_one_line(tmp_path):
    from helpers import run_cli
    cfg = tmp_path / "g.toml"
    cfg.write_text('[display]\nsize = [160, 120]\n[sync]\ncanvas = [320, 120]\n'
                   'viewport = [200, 0, 160, 120]\n')
    result = run_cli("run", "--config", str(cfg), "--seconds", "1")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "sync.viewport" in lines[0] and "reaches past the canvas" in lines[0]
    assert parse_config("", "g").sync.region((160, 120)) == (0, 0, 160, 120)
