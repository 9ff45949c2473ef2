"""Where beats come from: OSC /vt/beat on a real socket, MIDI clock's 24 pulses, an onset
tracker on a synthetic drum track, a sound card that is not there; and a show whose players
jump on the inbox's beats."""
from __future__ import annotations

import logging

import numpy as np
import pytest
from pythonosc.udp_client import SimpleUDPClient

from capture import load_clip
from installation.runtime.parts.beats import (
    AudioBeats,
    BeatInbox,
    MidiClockBeats,
    OnsetTracker,
    open_beats,
)
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.osc import OscLink
from installation.runtime.show import build_show
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.features import frame_features
from runtime_helpers import gallery_config
from web_helpers import wait_for


def test_osc_beats_land_on_the_frame_axis(tmp_path):
    cfg = gallery_config(tmp_path, "v4l2:0", osc='listen = "127.0.0.1:0"')
    link = OscLink(cfg.osc, StatusBoard(), 4)
    try:
        beats = open_beats(cfg, link, stack=None)
        client = SimpleUDPClient(*link.input.address)
        for _ in range(3):
            client.send_message("/vt/beat", [])
        client.send_message("/vt/beat", [1])  # a beat takes no argument
        wait_for(lambda: link.input.counts["received"] == 4, 30, what="four messages read")
        assert beats.counts["osc"] == 3 and link.input.counts["malformed"] == 1
    finally:
        link.close()
    inbox = BeatInbox()
    inbox.beat(10.0, "osc")
    inbox.beat(10.5, "osc")
    inbox.tick(frame=300, now=10.6, fps=30.0)  # frame 300 is shown at 10.6 s
    assert inbox.clock.frame == 300
    assert list(inbox.clock._heard) == pytest.approx([282.0, 297.0])
    inbox.tick(frame=301, now=10.633, fps=30.0)  # nothing new
    assert len(inbox.clock._heard) == 2


def test_midi_clock_marks_every_24th_pulse_from_start():
    inbox = BeatInbox()
    midi = MidiClockBeats(inbox)
    pulse = 0.5 / 24  # 120 bpm
    midi.feed(0xFA, 0.0)
    for k in range(24 * 4):
        midi.feed(0xF8, k * pulse)
    midi.feed(0xFC, 2.0)  # stopped: pulses mark nothing
    for k in range(48):
        midi.feed(0xF8, 2.0 + k * pulse)
    inbox.tick(0, 0.0, 30.0)
    assert list(inbox.clock._heard) == pytest.approx([0.0, 15.0, 30.0, 45.0])
    assert inbox.counts["midi"] == 4


def drum_track(rate: int, bpm: float, seconds: float, seed: int = 1):
    """Quiet noise with a decaying burst (a kick) on every beat, and the beat times."""
    rng = np.random.default_rng(seed)
    audio = 0.01 * rng.standard_normal(int(rate * seconds)).astype(np.float32)
    times = np.arange(0.25, seconds - 0.2, 60.0 / bpm)
    burst = int(0.08 * rate)
    envelope = np.exp(-np.arange(burst) / (0.015 * rate))
    for t in times:
        i = int(t * rate)
        audio[i:i + burst] += (0.6 * rng.standard_normal(burst) * envelope).astype(np.float32)
    return audio, times


def test_the_onset_tracker_finds_each_kick_and_nothing_else():
    rate = 44100
    audio, times = drum_track(rate, 120.0, 8.0)
    onsets = []
    tracker = OnsetTracker(rate, onsets.append)
    block = 700  # not a multiple of the hop: the ring buffer carries the rest
    for start in range(0, audio.size, block):
        chunk = audio[start:start + block]
        tracker.feed(chunk, (start + chunk.size - 1) / rate)
    onsets = np.array(onsets)
    assert onsets.size == times.size, (onsets, times)
    assert np.max(np.abs(onsets - times)) < 0.025  # within one 30 fps frame


def test_a_missing_sound_card_is_one_warning(caplog):
    with caplog.at_level(logging.WARNING):
        audio = AudioBeats("no such sound card", BeatInbox())
    audio.close()
    lines = [r for r in caplog.records if "audio input" in r.getMessage()]
    assert audio.stream is None and len(lines) == 1
    assert "plays on without beats from audio" in lines[0].getMessage()


def test_a_show_jumps_on_the_inbox_beats(fixture_clips):
    clip = load_clip(str(fixture_clips["back_and_forth"]))
    analysis = analyze_features(frame_features(clip.frames), TextureParams())
    show = build_show("c", (64, 48), analysis, seed=3, crossfade=0)
    inbox = BeatInbox()
    show.follow_beats(inbox.clock)
    fps, beat_every = 30.0, 0.5
    landings, next_beat = [], 0.3
    for frame in range(900):
        now = frame / fps
        while next_beat <= now:  # each beat heard as it happens, like OSC's
            inbox.beat(next_beat, "osc")
            next_beat += beat_every
        inbox.tick(frame, now, fps)
        show.steps()
        if show.jumps:
            landings.append(frame)
    beats = np.arange(0.3, 900 / fps, beat_every) * fps
    off = [f for f in landings if np.min(np.abs(beats - f)) > 3]
    near = [f for f in landings if np.min(np.abs(beats - f)) <= 1]
    assert len(landings) > 40 and len(near) >= 0.8 * len(landings)
    assert len(off) <= 2  # dead ends only (the clip's last frame)
