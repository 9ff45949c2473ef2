"""Texture quality: realised jump rate and jump visibility, the texture against the paper.

    python benchmarks/quality.py [--frames 20000] [--rates 0.25,0.5,1]

For each real clip (fixtures/real) and each synthetic fixture (made afresh by
fixtures/generate.py), at each asked rate: the texture as analysed by default with that
--jump-rate, and the paper's probabilities (P ~ exp(-F/sigma), pruned to local maxima above
0.01 of the whole row, the same minimum loop length and features) with sigma searched to the
rate the texture expects (the asked one where the clip's good jumps allow it); where the
paper cannot reach that rate, the texture is fitted again to the rate the paper reaches, so
both always compare at one rate. Each is played for --frames output frames (seeded, --crossfade 0); the table gives
the realised rate, mean and p90 visibility of the jumps played (64x48 colour thumbnails; 1 is
one ordinary frame step) and the ratio texture / paper of the mean visibility.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fixtures"))

from capture import load_clip  # noqa: E402
from installation.texture.analysis import TextureParams, analyze_features  # noqa: E402
from installation.texture.features import frame_features  # noqa: E402
from installation.texture.player import RandomPlayer, synthesize  # noqa: E402
from installation.texture.paper import paper_graph  # noqa: E402
from installation.texture.rate import jump_rate_per_frame  # noqa: E402
from installation.texture.visibility import Visibility  # noqa: E402


def played(graph, min_cost, n: int, frames: int, fps: float, vis: Visibility, seed: int = 0):
    seq = synthesize(RandomPlayer(graph, seed=seed, min_cost=min_cost), frames, 0, n)
    jumps = np.array([(i, j) for _, i, j in seq.jumps], dtype=np.int64).reshape(-1, 2)
    v = vis.of(jumps[:, 0], jumps[:, 1]) if len(jumps) else np.array([np.nan])
    return len(jumps) / frames * fps, float(np.mean(v)), float(np.percentile(v, 90))


def clips() -> dict[str, Path]:
    import generate  # fixtures/generate.py
    out = {name: ROOT / "fixtures" / "real" / f"{name}.{ext}"
           for name, ext in (("tree", "avi"), ("box", "mp4"))}
    out.update(generate.generate(Path(tempfile.mkdtemp(prefix="quality-"))))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=20000, help="output frames played per row")
    ap.add_argument("--rates", default="0.25,0.5,1", help="asked jump rates, jumps per second")
    ap.add_argument("--clips", default="", help="comma-separated clip names (default: all)")
    args = ap.parse_args()
    only = set(filter(None, args.clips.split(",")))
    rates = [float(r) for r in args.rates.split(",")]
    print(f"{'clip':15} {'asked':>5} | {'texture rate':>12} {'mean':>6} {'p90':>6} | "
          f"{'paper rate':>10} {'mean':>6} {'p90':>6} | {'ratio':>5}")
    for name, path in clips().items():
        if only and name not in only:
            continue
        clip = load_clip(str(path))
        vis = Visibility(clip.frames)
        feats = frame_features(clip.frames)
        for rate in rates:
            a = analyze_features(feats, TextureParams(jump_rate=rate, fps=clip.fps))
            tex = played(a.graph, a.future.min_cost, a.n, args.frames, clip.fps, vis)
            # the paper at the texture's own rate: methods compare at equal rates (where the
            # clip's good jumps cannot give the asked rate, the texture's differs from it)
            paper = paper_graph(a, a.jump_rate / clip.fps)
            reached = jump_rate_per_frame(paper, fallback=int(np.argmin(a.future.min_cost)))
            if abs(reached * clip.fps / a.jump_rate - 1) > 0.1:  # the paper cannot go there:
                # compare at the paper's rate instead, the texture fitted to it
                a = analyze_features(feats, TextureParams(jump_rate=reached * clip.fps,
                                                          fps=clip.fps))
                tex = played(a.graph, a.future.min_cost, a.n, args.frames, clip.fps, vis)
            pap = played(paper, a.future.min_cost, a.n, args.frames, clip.fps, vis)
            print(f"{name:15} {rate:5.2f} | {tex[0]:12.3f} {tex[1]:6.2f} {tex[2]:6.2f} | "
                  f"{pap[0]:10.3f} {pap[1]:6.2f} {pap[2]:6.2f} | {tex[1] / pap[1]:5.2f}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
