"""``demo``: the embedded default, runnable on a bare machine with no camera or controller."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from installation.clip_analysis import load_and_analyze
from installation.render_video import render_steps
from installation.synth import SynthOptions, synthesize_clip
from installation.texture.analysis import TextureParams

BUNDLED_CLIP = Path(__file__).resolve().parents[2] / "fixtures" / "clips" / "pendulum.avi"


def run_demo(args: argparse.Namespace) -> int:
    tex = load_and_analyze(str(args.clip), TextureParams())
    frames = int(round(args.seconds * tex.clip.fps))
    seq = synthesize_clip(tex.playing, SynthOptions(frames=frames, seed=args.seed))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    render_steps(tex.clip.frames, [seq.steps], str(out), tex.clip.fps)
    print(f"demo: played {args.clip} as a video texture for {args.seconds:g} s "
          f"({frames} frames, {len(seq.jumps)} jumps); the output is {out.resolve()}",
          file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("demo", help="play the bundled fixture clip headless into a video file",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--clip", default=str(BUNDLED_CLIP), help="clip to play")
    p.add_argument("--seconds", type=float, default=20.0, help="how long to play")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/demo.avi", help="video file to write")
    p.set_defaults(handler=run_demo)
