"""The flow synthesis' steadiness on generated clips, each figure beside the input's (issue 29):
run by ``benchmarks/flow.py`` before its speed table (``--quality-only`` for this alone).

The clips: the river fixture (``fixtures/flow_clip.py``), a coarse-grained faster river, and
smoke (``fixtures/smoke_clip.py``: puffs on a swirling curl flow whose speed varies 1 to 4 px a
frame along each streamline, so the maps shear and squeeze their sources).

- Laplacian contrast (mean absolute Laplacian of grey in the flowing area) per frame: lowest,
  highest, and the output's extremes over the input's mean;
- large-scale contrast (the standard deviation of grey blurred by 6 px in the flowing area:
  the puffs and swells a plain mix of phases washed out, which the Laplacian does not see):
  the mean over frames, and the output's over the input's;
- the contrast spectrum's peak at the restart period (a quarter period) and at half a period
  (the old two-phase rhythm) over the bins around it: about 1 for no rhythm;
- the inflow band (80 px where the water enters: the phases carry the inflow that far) against
  its own mirror image: the largest correlation over frames (30 of each), fold columns and
  24-row windows (``measure.mirror_correlation``), and its 99.9th percentile (the largest is a
  chance extreme of thousands of windows: a bank's edge across one);
- repeats: the least difference between any two output frames against the input's median step
  (a repeat would be sensor noise, a few grey levels), and how soon a source frame came back
  against 10 s or the clip's length.
"""
from __future__ import annotations

import time

import numpy as np

import flow_clip
import render
import smoke_clip
from installation.flow import measure
from installation.flow.plan import prepare
from installation.flow.playback import FlowRegion, render_frames

PERIOD = 60
OUTPUT = 450   # frames: 15 s at 30 fps, 2.5 times the clip
CLIPS = {
    "river (fixture, 180 frames)": (flow_clip.make_river, flow_clip.RiverSpec(frames=180)),
    "coarse river (grain 2 px, 3.3 px/frame)": (
        flow_clip.make_river, flow_clip.RiverSpec(frames=180, grain=2.0, speed=3.3)),
    "smoke (curl flow, 1-4 px/frame, 180 frames)": (smoke_clip.make_smoke,
                                                    smoke_clip.SmokeSpec(frames=180)),
}


def figures(clip: np.ndarray, fps: float) -> list[tuple[str, str, str]]:
    plan = prepare(clip, PERIOD).plan
    h, w = clip.shape[1:3]
    with render.create_context(headless=True, size=(w, h)) as context:
        with FlowRegion(context.ctx, clip, plan, seed=0, fps=fps) as region:
            out = np.stack(list(render_frames(region, OUTPUT)))
            restarts = [r for r in region.clock.restarts if r[0] < OUTPUT]
    given, got = (measure.contrast_series(f, plan.mask) for f in (clip, out))
    level = given.mean()
    rows = [("contrast lowest .. highest", f"{given.min():.2f} .. {given.max():.2f}",
             f"{got.min():.2f} .. {got.max():.2f}"),
            ("contrast extremes / input mean", "1.00",
             f"{got.min() / level:.3f} .. {got.max() / level:.3f}")]
    spread_given, spread_got = (measure.spread_series(f, plan.mask) for f in (clip, out))
    rows.append(("large-scale contrast (grey blurred 6 px: std) mean", f"{spread_given.mean():.2f}",
                 f"{spread_got.mean():.2f} ({spread_got.mean() / spread_given.mean():.3f})"))
    for name, period in (("restart period", PERIOD / 4), ("half period", PERIOD / 2)):
        rows.append((f"contrast spectrum peak at the {name} ({period:.0f} frames)",
                     f"{measure.modulation_peak(given, period):.1f}",
                     f"{measure.modulation_peak(got, period):.1f}"))
    band = slice(0, 80)
    mirrors = [measure.mirror_correlations(f, plan.mask, band) for f in (clip[::6], out[::15])]
    rows.append(("inflow band: correlation with its mirror image, largest",
                 *(f"{m.max():.3f}" for m in mirrors)))
    rows.append(("inflow band: correlation with its mirror image, 99.9th pct",
                 *(f"{np.quantile(m, 0.999):.3f}" for m in mirrors)))
    step = float(np.median(measure.steps(clip, plan.mask)))
    rows.append(("least difference of two frames (grey levels)", f"median step {step:.2f}",
                 f"{measure.least_difference(out, plan.mask, OUTPUT - 1):.2f}"))
    soonest = min((t - t0 for k, (t, _, s) in enumerate(restarts)
                   for t0, _, s0 in restarts[:k] if s0 == s), default=None)
    rows.append(("soonest a source frame came back (frames)",
                 f"limit {min(int(10 * fps), len(clip))}",
                 "never" if soonest is None else str(soonest)))
    return rows


def main() -> None:
    for name, (make, spec) in CLIPS.items():
        t0 = time.perf_counter()
        rows = figures(make(spec), spec.fps)
        print(f"{name}, {spec.width}x{spec.height}, period {PERIOD}, {OUTPUT} output frames "
              f"({time.perf_counter() - t0:.0f} s)")
        width = max(len(r[0]) for r in rows)
        print(f"  {'figure':<{width}}  {'input':>18}  {'output':>18}")
        for figure, given, got in rows:
            print(f"  {figure:<{width}}  {given:>18}  {got:>18}")


if __name__ == "__main__":
    main()
