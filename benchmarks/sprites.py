"""Video sprites: analysis time, the per-frame control step, render rate with many sprites.

    python benchmarks/sprites.py [--quick] [--playback]

Analysis: the fish fixture (fixtures/sprite_clip.py) of 600 and 1800 frames, mirrored (1200
and 3600 repertoire frames), from its true mattes: extraction, centroid-aligned features,
distances, costs and the 34 tables; its floor is the distance stage's one matrix product
(X X^T of the same features) timed alone. The background matte of the same frames is timed
beside it, against reading every frame once (the plate's floor). Control: one output frame of
wanted vector, wall bend and candidate choice, against one exp over a candidate row (what a
Markov step cannot avoid). Render: 1, 8 and 32 sprites on a 1920x1080 canvas with read-back,
against the background blit alone with read-back (a plain textured quad); and a pond step of
that many sprites (every player, with the avoidance between them) against that many lone
control steps.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)  # this folder holds render.py, which would shadow the package
sys.path.insert(1, str(ROOT / "fixtures"))

import sprite_clip  # noqa: E402
import sprite_runs  # noqa: E402
from installation.sprites.background_matte import BackgroundMatte  # noqa: E402
from installation.sprites.extract import extract_sprites  # noqa: E402
from installation.sprites.model import TURN_SLACK, analyze_sprite  # noqa: E402
from installation.sprites.pilot import Pilot  # noqa: E402
from installation.sprites.pond import Pond  # noqa: E402
from installation.sprites.sprite_distance import FEATURE_WIDTH, aligned_features  # noqa: E402
from installation.sprites.sprite_player import SpritePlayer  # noqa: E402
from installation.texture.analysis import TextureParams  # noqa: E402
from installation.texture.distance import centred  # noqa: E402

HD = (1920, 1080)


def best(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def analysis_rows(frames: int, rows: list) -> object:
    spec = sprite_clip.SpriteClipSpec(frames=frames, seed=frames)
    pictures, masks, _ = sprite_clip.make_sprite_clip(spec)
    pictures = np.array(pictures)
    params = TextureParams(feature_width=FEATURE_WIDTH)  # the sprite command's default
    t0 = time.perf_counter()
    clip = extract_sprites(pictures, masks, 30.0, mirror=True)
    model = analyze_sprite(clip, params)
    took = time.perf_counter() - t0
    x = centred(aligned_features(clip, params.feature_width))
    gemm = best(lambda: x @ x.T)
    rows.append((f"analysis, {frames} frames x2 mirrored ({clip.frames}), s", took, gemm,
                 "X X^T alone, s"))
    matte = best(lambda: BackgroundMatte(pictures).masks(), repeat=1)
    read = best(lambda: [f.astype(np.float32).sum() for f in pictures], repeat=1)
    rows.append((f"background matte, {frames} frames, s", matte, read, "read every frame, s"))
    return model


def control_rows(model, rows: list, steps: int = 3000) -> float:
    player = SpritePlayer(model, (1600, 1200), seed=0)
    pilot = Pilot(player, seed=0)
    t0 = time.perf_counter()
    for t in range(steps):
        player.advance(pilot.want((math.cos(t / 60), math.sin(t / 60))))
    per = (time.perf_counter() - t0) / steps
    row = np.random.default_rng(0).random(model.costs.dst.shape[1])
    floor = best(lambda: [np.exp(-row) for _ in range(1000)]) / 1000
    rows.append((f"control step, {model.frames} frames, us", per * 1e6, floor * 1e6,
                 "one exp over a candidate row, us"))
    return per


def render_rows(model, rows: list, single: float, frames: int = 60) -> None:
    import render
    from render.sprites import SpriteRenderer
    background = sprite_clip.background(HD, np.random.default_rng(0))
    with render.create_context(headless=True, size=HD) as context:
        with SpriteRenderer(context, HD, background) as renderer:
            def rate(draw) -> float:
                draw()
                renderer.read()
                t0 = time.perf_counter()
                for _ in range(frames):
                    draw()
                    renderer.read()
                return frames / (time.perf_counter() - t0)
            floor = rate(lambda: renderer.draw([]))
            for count in (1, 8, 32):
                pond = Pond(HD, capacity=count, seed=1)
                for _ in range(count):
                    pond.add(model)
                pond.step(None)
                fps = rate(lambda pond=pond: pond.draw(renderer))
                rows.append((f"render {count} sprites 1080p + read-back, fps", fps, floor,
                             "background blit + read-back, fps"))
                step = best(lambda pond=pond: [pond.step(None) for _ in range(10)], repeat=1) / 10
                rows.append((f"pond step, {count} sprites (all players, avoidance), ms",
                             step * 1e3, count * single * 1e3, "that many lone control steps"))


OLD_PLAYER = dict(dwell=0, fade_strictness=None)  # before issue 24
OLD_STEERED = dict(fade_strictness=1.0)  # before its heading continuity


def playback_rows(quick: bool) -> None:
    """Issue 24's figures, before and now: the fish left to wander (ghost frames a minute,
    turns per jump against the clip's turn rate, flips, the shortest dwell), and the
    straight-run creatures steered (the sprite measures, and the same figures of the stick
    run). Before: the players and tables as they were (no dwell, walls, fade rule or turn
    price for the wander; the fade rule of the core's steps and no turn price steered)."""
    from installation.sprites.measures import play_figures, steering_figures, step_disagreement
    params = TextureParams(feature_width=FEATURE_WIDTH)
    pictures, masks, _ = sprite_clip.make_sprite_clip(sprite_clip.SMALL)
    clip = extract_sprites(np.array(pictures), masks, 30.0)
    models = {"before": analyze_sprite(clip, params, turn_slack=None),
              "now": analyze_sprite(clip, params)}
    base = step_disagreement(models["now"])
    print(f"{'wander 60 s':<22} {'jumps/s':>7} {'ghost/min':>9} {'turn rate':>9} "
          f"{'turn med':>8} {'turn max':>8} {'over':>5} {'flips/min':>9} {'min dwell':>9}")
    for size in ((320, 240),) if quick else ((320, 240), (640, 480)):
        for label, kw, follow in (("before", OLD_PLAYER, False), ("now", {}, True)):
            player = SpritePlayer(models[label], size, seed=0, **kw)
            pilot = Pilot(player, seed=0, follow_bend=follow)
            if label == "before":  # the old player: no wall term either
                player._wall_ahead = lambda pos, dst: np.zeros(len(dst))
            steps = [player.current()] + [player.advance(pilot.want(None))
                                          for _ in range(1799)]
            f = play_figures(models[label], steps, 30.0, base)
            print(f"{label + ' ' + 'x'.join(map(str, size)):<22} {f.jumps_per_second:7.2f} "
                  f"{f.ghost_frames_per_minute:9.0f} {f.turn_rate_deg:9.1f} "
                  f"{f.jump_turn_median_deg:8.1f} {f.jump_turn_max_deg:8.1f} "
                  f"{f.over_turn_rate_share:5.0%} {f.flips_per_minute:9.0f} {f.shortest_dwell:9d}")
    print("steered: right/down/left/up within 45 deg after 1.5 s; skating px/frame; walls px "
          "past and share at the right; target (max after a quarter, over the start; final in "
          "radii); the stick run's ghost frames a minute, turn rate deg/frame, turn per jump "
          "median and max (deg), share of jumps over 2x the turn rate, flips a minute")
    print(f"{'creature':<19} {'right':>5} {'down':>5} {'left':>5} {'up':>5} {'skate':>5} "
          f"{'wall':>4} {'right':>5} {'tgt':>4} {'final':>5} {'j/s':>4} {'ghost':>5} "
          f"{'rate':>4} {'med':>5} {'max':>5} {'over':>4} {'flips':>5}")
    for name, spec in list(sprite_runs.CREATURES.items())[:2 if quick else None]:
        pictures, masks, truth = sprite_runs.make_runs_clip(spec)
        clip = extract_sprites(np.array(pictures), masks, 30.0, mirror=True)
        for label, kw, slack in (("before", OLD_STEERED, None), ("now", {}, TURN_SLACK)):
            m = analyze_sprite(clip, params, turn_slack=slack)
            s = steering_figures(m, truth["velocity"], **kw)
            w, f = s.within_45, s.stick_play
            print(f"{name + ' ' + label:<19} {w['right']:5.0%} {w['down']:5.0%} "
                  f"{w['left']:5.0%} {w['up']:5.0%} {s.skating_median:5.2f} "
                  f"{s.wall_overshoot:4.1f} {s.wall_right_share:5.0%} {s.target_ratio:4.2f} "
                  f"{s.target_final:5.2f} {s.jumps_per_second:4.2f} "
                  f"{f.ghost_frames_per_minute:5.1f} {f.turn_rate_deg:4.1f} "
                  f"{f.jump_turn_median_deg:5.1f} {f.jump_turn_max_deg:5.1f} "
                  f"{f.over_turn_rate_share:4.0%} {f.flips_per_minute:5.1f}")


def main() -> None:
    if "--playback" in sys.argv:
        playback_rows("--quick" in sys.argv)
        return
    quick = "--quick" in sys.argv
    rows: list = []
    model = None
    for frames in ((300,) if quick else (600, 1800)):
        model = analysis_rows(frames, rows)
    single = control_rows(model, rows)
    render_rows(model, rows, single, frames=20 if quick else 60)
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'value':>9}  {'floor':>9}  {'ratio':>6}  floor is")
    for name, value, floor, what in rows:
        print(f"{name:<{width}}  {value:9.3f}  {floor:9.3f}  {value / floor:6.2f}  {what}")
    print()
    playback_rows(quick)


if __name__ == "__main__":
    main()
