"""Video sprites: analysis time, the per-frame control step, render rate with many sprites.

    python benchmarks/sprites.py [--quick] [--playback] [--memory]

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

Memory (``--memory``): the peak RSS of ``installation sprite --scale S`` on the issue's
creature (fixtures/sprite_runs.py, 600 frames of 360x300) for S = 1, 2, 4, 8, each in a child
process, against a child that imports the same modules and decodes the clip once (the program
and its decoder, what no sprite can go under); the crops' own bytes grow with S squared.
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


OLD_PLAYER = dict(dwell=0, fade_strictness=None, hold_heading=False)  # before issue 24
LAST_PLAYER = dict(hold_heading=False)  # the last round: heading continuity a price only
OLD_STEERED = dict(fade_strictness=1.0)  # before its heading continuity
WANDER_HEAD = (f"{'wander 60 s':<24} {'jumps/s':>7} {'ghost/min':>9} {'flips/min':>9} "
               f"{'>1x rate':>8} {'>2x rate':>8} {'dead ends':>9} {'skates/min':>10} "
               f"{'wall px':>7} {'min dwell':>9}")


def wander_row(label: str, model, size, seed: int, base: float, player: dict,
               pilot: dict) -> None:
    """One wander of 60 s: jumps, ghost frames, flips (jumps turning over 135 degrees), the
    share of jumps turning more than the clip's turn rate and twice it, the player's dead ends
    (no candidate kept the heading or the canvas), skates (moves not by the shown frame's own
    velocity), the most any picture reached past the canvas, and the shortest dwell."""
    from installation.sprites.measures import play_figures
    p = SpritePlayer(model, size, seed=seed, **player)
    if label.startswith("issue"):  # the player before issue 24: no wall term either
        p._wall_ahead = lambda pos, dst: np.zeros(len(dst))
    pi = Pilot(p, seed=seed, **pilot)
    steps = [p.current()] + [p.advance(pi.want(None)) for _ in range(1799)]
    f = play_figures(model, steps, 30.0, base)
    pos = np.array([s.pos for s in steps])
    e = model.extents[[s.frame for s in steps]]
    wall = max(0.0, float(np.max(np.concatenate([
        -(pos[:, 0] + e[:, 0]), -(pos[:, 1] + e[:, 1]), pos[:, 0] + e[:, 2] - size[0],
        pos[:, 1] + e[:, 3] - size[1]]))))
    print(f"{label:<24} {f.jumps_per_second:7.2f} {f.ghost_frames_per_minute:9.0f} "
          f"{f.flips_per_minute:9.1f} {f.over_own_rate_share:8.0%} "
          f"{f.over_turn_rate_share:8.0%} {p.dead_ends:9d} {f.skates_per_minute:10.1f} "
          f"{wall:7.1f} {f.shortest_dwell:9d}")
    if p.pinned is not None:  # the player's one line where the clip cannot turn from a wall
        print(f"  {p.pinned}")


def playback_rows(quick: bool) -> None:
    """Issue 24's figures: the fish left to wander, as the issue found it, as the last round
    left it (the turn a price) and now (held hard, with the look-ahead and the walls planned
    from the repertoire's own ways on, installation/sprites/clearance.py), on 320x240 and
    640x480 and three seeds; then the seven straight-run creatures wandering on their own
    clip's canvas, last round and now; then the creatures steered (the sprite measures, and
    the same figures of the stick run), before their heading price and now."""
    from installation.sprites.measures import steering_figures, step_disagreement
    params = TextureParams(feature_width=FEATURE_WIDTH)
    pictures, masks, _ = sprite_clip.make_sprite_clip(sprite_clip.SMALL)
    clip = extract_sprites(np.array(pictures), masks, 30.0)
    models = {"issue": analyze_sprite(clip, params, turn_slack=None),
              "now": analyze_sprite(clip, params)}
    base = step_disagreement(models["now"])
    print(WANDER_HEAD)
    rounds = (("issue", "issue", OLD_PLAYER, dict(follow_bend=False, look_ahead=False)),
              ("last", "now", LAST_PLAYER, dict(look_ahead=False)), ("now", "now", {}, {}))
    for size in ((320, 240),) if quick else ((320, 240), (640, 480)):
        for seed in (0,) if quick else (0, 1, 2):
            for label, model, player, pilot in rounds:
                wander_row(f"fish {label} {size[0]}x{size[1]} s{seed}", models[model], size,
                           seed, base, player, pilot)
    creatures = list(sprite_runs.CREATURES.items())[:2 if quick else None]
    runs = {}
    for name, spec in creatures:
        pictures, masks, truth = sprite_runs.make_runs_clip(spec)
        runs[name] = (extract_sprites(np.array(pictures), masks, 30.0, mirror=True), truth)
        m = analyze_sprite(runs[name][0], params)
        b = step_disagreement(m)
        for label, _, player, pilot in rounds[1:]:
            wander_row(f"{name} {label}", m, spec.size, 0, b, player, pilot)
    print("steered: right/down/left/up within 45 deg after 1.5 s; skating px/frame; walls px "
          "past and share at the right; target (max after a quarter, over the start; final in "
          "radii); the stick run's ghost frames a minute, turn rate deg/frame, turn per jump "
          "median and max (deg), share of jumps over 2x the turn rate, flips a minute")
    print(f"{'creature':<19} {'right':>5} {'down':>5} {'left':>5} {'up':>5} {'skate':>5} "
          f"{'wall':>4} {'right':>5} {'tgt':>4} {'final':>5} {'j/s':>4} {'ghost':>5} "
          f"{'rate':>4} {'med':>5} {'max':>5} {'over':>4} {'flips':>5}")
    for name, _ in creatures:
        clip, truth = runs[name]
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


def memory_rows(quick: bool) -> None:
    import dataclasses
    import tempfile

    sys.path.insert(2, str(ROOT / "benchmarks"))
    from analyze import measured
    with tempfile.TemporaryDirectory() as tmp:
        spec = dataclasses.replace(sprite_runs.ISSUE, frames=200 if quick else 600)
        clip = str(sprite_runs.write_runs_clip(Path(tmp), spec))

        def peak(code: str) -> float:
            """MB: the peak RSS of a child running ``code``, started by analyze.py's launcher
            (a child forked from this process would count the clip this one holds)."""
            return measured([sys.executable, "-c", code])[2]

        floor = peak("import installation.sprites.sprite_source, installation.sprites.model\n"
                     "from capture import open_clip\n"
                     f"with open_clip({clip!r}) as r:\n    [0 for _ in r.frames()]")
        print(f"{'sprite --scale S, ' + str(spec.frames) + ' frames 360x300':<40} "
              f"{'peak MB':>8} {'floor MB':>9} {'ratio':>6}  floor is")
        for scale in (1, 2) if quick else (1, 2, 4, 8):
            args = ["sprite", clip, "--frames", "30", "--scale", str(scale), "--size",
                    "2880x2400"]
            mb = peak(f"import sys\nfrom installation.cli import main\nsys.exit(main({args!r}))")
            print(f"{'scale ' + str(scale):<40} {mb:8.0f} {floor:9.0f} {mb / floor:6.2f}  "
                  f"import and decode the clip once")


def main() -> None:
    if "--playback" in sys.argv:
        playback_rows("--quick" in sys.argv)
        return
    if "--memory" in sys.argv:
        memory_rows("--quick" in sys.argv)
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
