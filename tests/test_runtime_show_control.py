"""The gallery with a MIDI performance and [texture] on_beat: the replayed MIDI clock (120 bpm)
reaches the players through the gallery's own loop, and the library clip's jumps land on its
beats. On a frame-counting clock, so the result does not depend on the machine's speed."""
from __future__ import annotations

import numpy as np

from capture import ClipLibrary, Recorder, load_clip
from installation.controllers.midi_recording import MidiRecording
from installation.runtime.gallery import Gallery
from runtime_helpers import gallery_config

FPS = 30.0


def test_the_gallery_jumps_on_the_midi_clock(tmp_path, fixture_clips):
    clip = load_clip(str(fixture_clips["dead_end"]))
    rec = Recorder(ClipLibrary(str(tmp_path / "library"))).start(
        "dead_end", fps=FPS, size=(clip.frames.shape[2], clip.frames.shape[1]), source="test")
    for frame in clip.frames:
        rec.write(frame)
    rec.finish()
    pulses = 24 * 2 * 60 * 20  # 20 minutes of 120 bpm clock: longer than the catalog needs
    perf = MidiRecording("clock", [(0.0, bytes([0xFA]))] + [
        (k * 0.5 / 24, bytes([0xF8])) for k in range(pulses)])
    perf.save(tmp_path / "clock.jsonl")
    cfg = gallery_config(
        tmp_path, f"replay:{fixture_clips['pendulum']}",
        recording='seconds = 2\ntrigger = "button"',
        attract="clip_seconds = 600\ncrossfade_seconds = 0.5\nidle_seconds = 60",
        texture="on_beat = true\ncrossfade = 0",
        midi=f'port = "replay:{tmp_path / "clock.jsonl"}"')
    landings: list[int] = []
    played: list[int] = []
    holder: list[Gallery] = []

    def watch(g: Gallery) -> None:
        if g.show is not None and g.show.clip_id == "dead_end":
            played.append(g.frames_drawn - 1)
            landings.extend(g.frames_drawn - 1 for _ in g.show.jumps)
            if len(played) >= 600:
                g.stop_requested.set()

    gallery = Gallery(cfg, seconds=None, pace=False, camera_pace=True,
                      clock=lambda: holder[0].frames_drawn / FPS if holder else 0.0,
                      on_frame=watch)
    holder.append(gallery)
    assert gallery.run() == 0
    assert len(played) >= 600
    first = played[0]
    beats = np.arange(0, pulses // 24) * 15.0  # beat k at frame 15 k (0.5 s at 30 fps)
    jumps = [f for f in landings if f > first + 60]  # once three beats of play are heard
    near = [f for f in jumps if np.min(np.abs(beats - f)) <= 1]
    off = [f for f in jumps if np.min(np.abs(beats - f)) > 3]
    span = (played[-1] - first - 60) / 15.0
    print(f"beats {span:.0f}, jumps {len(jumps)}, within 1 frame {len(near)}, "
          f"more than 3 off {len(off)}")
    assert len(jumps) >= 0.5 * span  # at least every other beat carries a jump
    assert len(near) >= 0.8 * len(jumps) and len(off) <= 0.1 * len(jumps), (near, jumps)
