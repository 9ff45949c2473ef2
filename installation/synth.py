"""Offline synthesis: a texture's player run for N frames, written as a sequence and a video."""
from __future__ import annotations

import json
from dataclasses import dataclass

from installation.texture.analysis import Analysis
from installation.texture.loops import best_loop, schedule
from installation.texture.player import LoopPlayer, RandomPlayer, Sequence, synthesize


@dataclass(frozen=True)
class SynthOptions:
    frames: int
    seed: int = 0
    mode: str = "random"  # random | loop
    crossfade: int = 3
    loop_range: tuple[int, int] | None = None  # None: from the minimum gap to the longest loop


def make_player(analysis: Analysis, options: SynthOptions):
    """The player a mode asks for: a seeded Markov chain, or the best loop in a length range."""
    if options.mode == "random":
        return RandomPlayer(analysis.graph, seed=options.seed, start=0,
                            min_cost=analysis.future.min_cost)
    if options.mode == "loop":
        lo, hi = options.loop_range or (analysis.params.min_gap, analysis.params.max_loop_length)
        return LoopPlayer(schedule(best_loop(analysis.loops, lo, hi)))
    raise ValueError(f"unknown mode {options.mode!r}; use random or loop")


def synthesize_clip(analysis: Analysis, options: SynthOptions) -> Sequence:
    if options.frames < 1:
        raise ValueError(f"--frames must be at least 1, got {options.frames}")
    if options.crossfade < 0:
        raise ValueError(f"--crossfade must be 0 (cuts) or more, got {options.crossfade}")
    return synthesize(make_player(analysis, options), options.frames, options.crossfade,
                      analysis.n)


def sequence_document(seq: Sequence, fps: float, **extra) -> dict:
    """The SEQ.json contract: fps, the frame shown at each output frame, and the jumps."""
    doc = {"fps": fps, "frames": seq.frames, "jumps": [list(j) for j in seq.jumps]}
    doc.update(extra)
    return doc


def write_json(path: str, doc: dict) -> None:
    with open(path, "w") as fh:
        json.dump(doc, fh)
        fh.write("\n")
