"""A live clip's show grows with its analysis: after replace_graph the fades measure the new
analysis, so a jump into a frame the first analysis did not have fades (or cuts) instead of
indexing past the first analysis' distance matrix (the IndexError the gallery's sprite tests
met in texture/fades.py)."""
from __future__ import annotations

from installation.runtime.show import build_show
from installation.texture.analysis import TextureParams, analyze_features
from installation.texture.features import frame_features


def test_a_grown_analysis_brings_its_own_fades(fixture_clips):
    from capture import load_clip
    frames = load_clip(str(fixture_clips["back_and_forth"])).frames
    params = TextureParams(jump_rate=1.0, crossfade=3)
    early = analyze_features(frame_features(frames[:40]), params)
    grown = analyze_features(frame_features(frames), params)
    show = build_show("live", (64, 48), early, crossfade=3)
    show.replace_graph(0, grown)
    track = show.tracks[0]
    beyond = [(a, b) for a, b in zip(grown.graph.src, grown.graph.dst)
              if b != a + 1 and b >= early.n]
    assert beyond, "the grown clip has jumps into frames the early one did not have"
    a, b = beyond[0]
    length = track.stepper.fader.fades(int(a), int(b))  # raised IndexError before
    assert 0 <= length <= 3
    track.player.frame = int(a)
    for _ in range(3 * grown.n):  # play on the grown graph: every jump's fade is measured
        track.step()
