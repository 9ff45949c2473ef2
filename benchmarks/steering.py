"""How fast the stick takes effect, from the controller report on, and what a report costs.

    python benchmarks/steering.py [TRIALS]        (default 200)

Delay: a player wanders freely for a random while, then the controller recording
fixtures/controllers/ds4_right_left.jsonl is replayed through the real input path (report ->
HID decode -> normalise -> mapping -> steering tables) on the output clock: the stick goes right
at 0.5 s and left at 3.5 s. Each command's delay runs from the first output frame whose report
shows the new direction to the first of 5 frames in a row that follow it (moving the wanted way
on the back-and-forth fixture for direction control; inside the leftmost or rightmost range of
the pendulum for range control). The delay is counted in output frames (the player runs on
the output clock, not the wall clock); floor 0: the frame right after the command already follows
it. Decode: microseconds per DS4 report (benchmarks/controller_decode.py) against the floor
of touching its 64 bytes once (one int.from_bytes of the whole report).

Variety while steered (issue 23, clause 6: the control tables keep the variety of free play):
on the held-out shuttle and two shuttles (fixtures/scenes.py, true directions), the stick held
right, then left, for HELD output frames each, and on the real box.mp4 and tree.avi for
REAL_HELD (the frames their velocities see moving that way), at the default jump rate and
dwell; over the second half of each hold: the share of steps that move the held way, and
coverage, evenness and top-jump share *among the frames that move that way* (a stick held
right should show every right-moving frame, evenly), beside the same figures of free play (no
stick) over the same frames, and the period (0: never repeats). Floor: free play's own
figures (coverage 0.9x, evenness 0.8x, top-jump share max(0.3, free play's), never periodic),
and 0.9 of steps following; "!" marks a row that misses its floor. A clip with fewer than
two runs of frames moving a way longer than the dwell cannot follow that way (a line says
so): it plays freely there (variety first), and its follow row is free play's.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[0] = str(ROOT)  # this folder holds render.py, which would shadow the package

from benchmarks.controller_decode import decode_time_per_report  # noqa: E402
from capture import load_clip  # noqa: E402
from installation.controllers import Recording, SteeringMapper, open_controller  # noqa: E402
from installation.texture.analysis import TextureParams, analyze_features  # noqa: E402
from installation.texture.features import frame_features  # noqa: E402
from installation.texture.player import SteeredPlayer, held_play  # noqa: E402
from installation.texture.steered_selection import cannot_follow  # noqa: E402
from installation.texture.steering import SteeringTables, moving_along  # noqa: E402
from installation.texture.variety import shortest_period  # noqa: E402
from installation.texture.velocity import frame_velocities  # noqa: E402

sys.path.insert(0, str(ROOT / "fixtures"))
from scenes import shuttle, two_shuttles  # noqa: E402

CLIPS = ROOT / "fixtures" / "clips"
STICK = ROOT / "fixtures" / "controllers" / "ds4_right_left.jsonl"
FPS = 30.0
HOLD = 5
HELD = 6000  # output frames the stick is held each way for the variety table
REAL_HELD = 1200  # the same on the real clips (box.mp4 is 455 frames, tree.avi 68)
REAL = ROOT / "fixtures" / "real"


def delays(tables, trials, mode, reached, rng) -> np.ndarray:
    """Output frames from each stick command (a change of the stick's side in the replayed reports)
    until the played frames follow it; ``reached(side, prev, frame)``, side +1 right, -1 left."""
    out = []
    for k in range(trials):
        player = SteeredPlayer(tables, seed=k)
        for _ in range(int(rng.integers(10, 200))):  # wander freely first
            player.step()
        now = [0.0]
        mapper = SteeringMapper(mode=mode)
        with open_controller(f"replay:{STICK}", clock=lambda now=now: now[0],
                             threaded=False) as ctl:
            side, since, run = 0, None, 0
            for t in range(int(6.5 * FPS)):
                now[0] = t / FPS
                s = mapper.update(ctl.poll())
                player.steer(s.mode, s.vector, s.jump_rate)
                new_side = 0 if s.vector is None else (1 if s.vector[0] > 0 else -1)
                if new_side != side:
                    side, since, run = new_side, t, 0
                prev = player.frame
                frame, _ = player.step()
                if since is not None and side != 0:
                    run = run + 1 if reached(side, prev, frame) else 0
                    if run == HOLD:
                        out.append(t - HOLD + 1 - since)
                        since = None
    return np.array(out)


def subset_variety(shown: np.ndarray, jumps: list, members: np.ndarray) -> tuple:
    """(coverage, evenness, top-jump share) of play ``shown`` among the frames ``members``
    (a boolean mask over the clip): how much of that part is shown, and how evenly."""
    inside = shown[members[shown]]
    shares = np.bincount(inside, minlength=members.size)[members] / max(inside.size, 1)
    nz = shares[shares > 0]
    even = float(np.exp(-np.sum(nz * np.log(nz)))) / members.sum() if nz.size else 0.0
    if jumps:
        _, counts = np.unique(np.array(jumps), axis=0, return_counts=True)
        top = float(counts.max() / counts.sum())
    else:
        top = 0.0
    return float(np.count_nonzero(shares)) / members.sum(), even, top


def ratio(value: float, floor: float) -> str:
    return f"{value / floor:.2f}" if floor > 0 else "-"


def miss(missed: bool) -> str:
    """The mark of a row that misses its floor (clause 6: follow on 0.9 of steps; clause 1
    against free play: coverage 0.9x, evenness 0.8x, top share max(0.3, free play's), never
    periodic)."""
    return " !" if missed else ""


def longest_run(members: np.ndarray) -> int:
    """The longest run of consecutive frames in ``members`` (a mask)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], members.astype(int), [0]])))
    return int((edges[1::2] - edges[::2]).max()) if edges.size else 0


def clip_rows(name: str, frames: np.ndarray, fps: float, truth: np.ndarray | None,
              held: int) -> list[tuple[str, str, str, str]]:
    """The variety rows of one clip held right, then left, for ``held`` frames each. The
    frames that move a way are ``truth`` where the clip is generated, else those the
    velocities see moving within 90 degrees of it (what the tables ask for)."""
    a = analyze_features(frame_features(frames), TextureParams(fps=fps))
    velocity = frame_velocities(frames)
    tables = SteeringTables(a, velocity=velocity)
    free, free_jumps = held_play(tables, None, held)
    rows = []
    for way, side in (("right", 1), ("left", -1)):
        members = (truth == side) if truth is not None else moving_along(velocity,
                                                                           (side, 0.0))
        asked = moving_along(velocity, (side, 0.0))
        lost = cannot_follow(asked, a.params.dwell)
        if lost:
            rows.append((f"{name} held {way}: cannot follow (plays freely)",
                         f"longest run {longest_run(asked)} frames",
                         f"dwell {a.params.dwell} frames, 2 runs longer", "-"))
        shown, jumps = held_play(tables, (float(side), 0.0), held)
        follow = float(members[shown].mean())
        cov, even, top = subset_variety(shown, jumps, members)
        fcov, feven, ftop = subset_variety(free, free_jumps, members)
        period = shortest_period(shown)
        distinct = np.unique(shown[members[shown]]).size
        rows += [(f"{name} held {way}: steps that move {way}", f"{follow:.3f}",
                  "0.9 (the aim)" if not lost else "- (cannot follow)",
                  f"{follow / 0.9:.2f}" + miss(follow < 0.9 and not lost)),
                 (f"{name} held {way}: coverage of {way}-moving frames",
                  f"{cov:.2f} ({distinct} of {members.sum()})", f"{fcov:.2f} (free play)",
                  ratio(cov, fcov) + miss(cov < 0.9 * fcov)),
                 (f"{name} held {way}: evenness there", f"{even:.2f}",
                  f"{feven:.2f} (free play)", ratio(even, feven) + miss(even < 0.8 * feven)),
                 (f"{name} held {way}: top-jump share, period", f"{top:.2f}, {period}",
                  f"max(0.3, {ftop:.2f} free play), 0",
                  "-" + miss(top > max(0.3, ftop) or period > 0))]
    return rows


def variety_rows() -> list[tuple[str, str, str, str]]:
    """The shuttle and two shuttles (generated: true directions) for HELD frames, box and tree
    (real) for REAL_HELD."""
    rows = []
    for name, make in (("shuttle", shuttle), ("two shuttles", two_shuttles)):
        frames, direction = make()
        rows += clip_rows(name, frames, FPS, direction, HELD)
    for name in ("box.mp4", "tree.avi"):
        clip = load_clip(str(REAL / name))
        rows += clip_rows(name, clip.frames, clip.fps, None, REAL_HELD)
    return rows


def main(trials: int) -> None:
    rng = np.random.default_rng(0)
    clip = load_clip(str(CLIPS / "back_and_forth.avi")).frames
    truth = np.array(json.loads((CLIPS / "back_and_forth.json").read_text())["direction"])
    a = analyze_features(frame_features(clip))
    tables = SteeringTables(a, velocity=frame_velocities(clip))
    direction = delays(tables, trials, "direction", lambda side, prev, f: truth[f] == side,
                       rng)
    pend = load_clip(str(CLIPS / "pendulum.avi")).frames
    pa = analyze_features(frame_features(pend))
    ptables = SteeringTables(pa)
    ranges = ptables.ranges
    target = {-1: ranges[0], 1: ranges[-1]}
    in_range = delays(ptables, trials, "range",
                      lambda side, prev, f: target[side][0] <= f <= target[side][1], rng)

    data = [r for _, r in Recording.load(STICK).reports]
    t0 = time.perf_counter()
    for _ in range(20):
        for r in data:
            int.from_bytes(r, "little")
    floor_us = (time.perf_counter() - t0) / (20 * len(data)) * 1e6
    decode = decode_time_per_report()

    rows = [("figure", "measured", "floor", "ratio")]
    for name, d in (("direction", direction), ("range", in_range)):
        for q in (50, 95):
            v = np.percentile(d, q)
            rows.append((f"{name} control delay p{q}",
                         f"{v:.1f} frames ({v * 1e3 / FPS:.0f} ms at {FPS:g} fps)", "0 frames",
                         "-"))
    for stage in ("decode", "normalise", "replay_poll"):
        us = decode[stage]
        rows.append((f"report {stage}", f"{us:.1f} us", f"{floor_us:.1f} us (unpack)",
                     f"{us / floor_us:.1f}x"))
    rows += variety_rows()
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
