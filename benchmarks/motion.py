"""Motion Graphs: the distance matrix against N (running sums beside the direct windowed
implementation, same run); path fitting on the paths of fixtures/mocap/paths.py: RMS, worst
and arrival error against the path's length, the time taken against the path's length at the
capture's median pace, and the search time per commit; planted-foot slide, source against
random walks before and after foot planting (issue 29, clause 2); motion matching against the
graph on the same capture and stick stream (clause 3, :func:`matching_table`); multi-style path
fitting, a walk and a run-like take in one graph (clause 4, :func:`styles_table`).

    .venv/bin/python benchmarks/motion.py [--max-n 10000]
        [--only distance,paths,feet,matching,styles]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "fixtures" / "mocap"))
from paths import SHAPES, shape  # noqa: E402
from walker import walker  # noqa: E402

from installation.motion.blend import Takes  # noqa: E402
from installation.motion.bvh import (  # noqa: E402
    Motion,
    forward_kinematics,
    joint_positions,
    parse_bvh,
    read_bvh,
)
from installation.motion.contacts import slide  # noqa: E402
from installation.motion.graph import build_graph  # noqa: E402
from installation.motion.ik import foot_planter  # noqa: E402
from installation.motion.matching import (  # noqa: E402
    Matcher,
    follow_path,
    match_walk,
    stick_heading,
)
from installation.motion.matching_features import HORIZONS, build_database, facing  # noqa: E402,E501
from installation.motion.path import Path as GroundPath  # noqa: E402
from installation.motion.path import StickDriver, fit_path, style_shares  # noqa: E402
from installation.motion.synthesis import Walker, random_walk  # noqa: E402
from installation.motion.window_distance import distance_matrix, distance_matrix_direct  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-n", type=int, default=10000)
    ap.add_argument("--only", default="distance,paths,feet,matching,styles")
    args = ap.parse_args()
    only = set(args.only.split(","))
    if "styles" in only:
        styles_table()
    if "feet" in only:
        feet_table()
    if "matching" in only:
        matching_table()
    if "distance" in only:
        distance_table(args.max_n)
    if "paths" in only:
        paths_table()


def distance_table(max_n: int) -> None:
    base = joint_positions(read_bvh(ROOT / "fixtures" / "mocap" / "mocapbank.bvh"))
    rng = np.random.default_rng(0)
    print("| N | running sums, 2 threads | 1 thread | direct windowed (same run) |")
    print("| --- | --- | --- | --- |")
    for n in [n for n in (200, 1000, 4000, 10000) if n <= max_n]:
        p = (np.tile(base, (n // len(base) + 1, 1, 1))[:n]
             + rng.normal(0, 0.5, (n,) + base.shape[1:]))
        t0 = time.perf_counter()
        distance_matrix(p, p, 10)
        fast = time.perf_counter() - t0
        t0 = time.perf_counter()
        distance_matrix(p, p, 10, workers=1)
        one = time.perf_counter() - t0
        m = 60  # the direct one pair by pair on a slice, scaled to N x N
        t0 = time.perf_counter()
        distance_matrix_direct(p[:m + 9], p[:m + 9], 10)
        direct = (time.perf_counter() - t0) * (n / m) ** 2
        print(f"| {n:,} | {fast:.2f} s | {one:.2f} s | {direct:.0f} s (from {m} x {m}) |")


def paths_table() -> None:
    text, truth = walker()
    takes = Takes.load([parse_bvh(text)])
    graph = build_graph(takes, 10)
    pace = takes.median_speed() * takes.motions[0].fps
    print(f"\npath fitting on the walker fixture (median pace {pace:.0f} cm/s; horizon 60, "
          f"commit 15 frames, which a fit caps at 10; --frames 9000): errors as % of the path's "
          "length")
    print("| path | length | RMS | worst | arrival | taken | at the median pace | "
          "search per commit, median / max |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in SHAPES:
        path = GroundPath(shape(name, 2400.0, truth[::5]))
        w = Walker(graph, 0)
        timings: list[float] = []
        fit_path(w, path, 9000, 60, 15, timings)
        root = np.array([t[0][[0, 2]] for t in w.out.trans])
        err = path.errors(root)[1]
        pct = 100 / path.length
        print(f"| {name} | {path.length:.0f} cm | {np.sqrt((err ** 2).mean()) * pct:.1f}% | "
              f"{err.max() * pct:.1f}% | {np.linalg.norm(root[-1] - path.points[-1]) * pct:.1f}% | "
              f"{len(root) / takes.motions[0].fps:.1f} s | {path.length / pace:.1f} s | "
              f"{np.median(timings) * 1000:.0f} / {max(timings) * 1000:.0f} ms |", flush=True)


def retimed(m: Motion, rate: float, name: str) -> Motion:
    """``m`` played ``rate`` times as fast: every channel resampled linearly at ``rate`` frames
    a frame (angles unwrapped first), the frame time kept; the root covers ``rate`` times the
    ground a second with the same stride. Generated data, with a known answer."""
    t = np.arange(0.0, m.frames - 1, rate)
    ch = m.channels.copy()
    angle = np.array([not c.endswith("position") for j in m.skeleton.joints for c in j.channels])
    ch[:, angle] = np.degrees(np.unwrap(np.radians(ch[:, angle]), axis=0))
    frames = np.arange(m.frames)
    return Motion(m.skeleton, m.frame_time,
                  np.column_stack([np.interp(t, frames, c) for c in ch.T]), name)


def styles_table() -> None:
    """Multi-style path fitting (issue 29, clause 4): a walk and its run-like twin (1.6 times
    the cadence, the same stride) in one graph; paths whose thirds ask for walk, run, walk (or
    run, walk, run; the zig-zag also walk, run, walk, run, a leg each); per stretch, the share
    of output frames from the asked style's take, and the path error. A path with no styles is
    the control: the shares it happens to reach."""
    turns = [(1.0, 0.0), (1.5, 45.0), (1.0, 0.0), (1.5, -60.0), (1.0, 0.0)]
    bank = read_bvh(ROOT / "fixtures" / "mocap" / "mocapbank.bvh")
    # (label, takes, path length, shapes): on mocapbank and its twin even the S's points are
    # not followed (RMS 13% of 300 units), so only the S: what the styles do where the path fails
    sets = [("walker, 6 s takes", [parse_bvh(walker(turns=turns)[0]),
                                   parse_bvh(walker(speed=192.0, stride_hz=1.6, turns=turns)[0])],
             1800.0, ("s", "arc", "zigzag")),
            ("mocapbank.bvh", [bank, retimed(bank, 1.6, "run")], 300.0, ("s",))]
    print("\nstyles: a walk and a run (the walk at 1.6x cadence, same stride) in one graph; "
          "the path's thirds ask for the styles; share: output frames from the asked take")
    print("| takes | path | length | styles | frames per stretch | share per stretch | RMS | "
          "arrival | CPU |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, motions, length, names in sets:
        takes = Takes.load(motions)
        graph = build_graph(takes, 10)
        for name in names:
            points = shape(name, length)
            n = len(points)
            # the zig-zag's four legs also ask for a style each, each switch on a corner
            per_leg = [("walk", "run", "walk", "run")] if name == "zigzag" else []
            for order in [("walk", "run", "walk"), ("run", "walk", "run"), *per_leg, None]:
                if order is None and name != "s":
                    continue
                asked = order or ("walk", "run", "walk")
                marks = [(k * n // len(asked), label) for k, label in enumerate(asked)]
                path = GroundPath(points, styles=marks if order else ())
                w = Walker(graph, 0, styles=["walk", "run"])
                t0 = time.process_time()
                fit_path(w, path, 9000, 60, 15)
                cpu = time.process_time() - t0
                root = np.array([t[0][[0, 2]] for t in w.out.trans])
                progress, err = path.errors(root)
                shares = style_shares(GroundPath(points, styles=marks), progress,
                                      w.frame_styles())
                pct = 100 / path.length
                what = "/".join(order) if order else "none (" + "/".join(asked) + " scored)"
                print(f"| {label} | {name} | {path.length:.0f} | {what} | "
                      f"{' / '.join(str(f) for _, f, _ in shares)} | "
                      f"{' / '.join(f'{x:.2f}' for _, _, x in shares)} | "
                      f"{np.sqrt((err ** 2).mean()) * pct:.1f}% | "
                      f"{np.linalg.norm(root[-1] - path.points[-1]) * pct:.1f}% | {cpu:.1f} s |",
                      flush=True)


def feet_table() -> None:
    """Planted-toe slide of mocapbank.bvh against random walks of its graph, before and after
    :class:`~installation.motion.ik.FootPlanter` (the source's own figures are the floor)."""
    takes = Takes.load([read_bvh(ROOT / "fixtures" / "mocap" / "mocapbank.bvh")])
    graph = build_graph(takes, 10)
    planter, contacts = foot_planter(takes)
    toes = [f.toe for f in planter.rule.feet]
    fps = takes.motions[0].fps
    src = slide([(takes.positions[0][:, toes], contacts[0])], fps)
    print(f"\nplanted feet, mocapbank.bvh ({takes.nodes} frames, {fps:.0f} fps): planted below "
          f"toe heights {np.round(planter.rule.height_limit, 1).tolist()} and "
          f"{planter.rule.speed_limit:.1f} units/s")
    print("| motion | planted steps | median slide | / source | largest step | / source |")
    print("| --- | --- | --- | --- | --- | --- |")
    print(f"| source | {src.steps} | {src.median:.2f} /s | 1.00 | {src.largest:.3f} | 1.00 |")
    for seed in range(3):
        w = Walker(graph, int(np.flatnonzero(graph.keep)[0]))
        random_walk(w, 900, np.random.default_rng(seed))
        for label in ("before", "after"):
            if label == "after":
                foot_planter(takes)[0].plant_output(w.out, contacts)
            sl = output_slide(takes, w.out, contacts, toes)
            print(f"| random walk, seed {seed}, {len(w.out.transitions)} jumps, {label} | "
                  f"{sl.steps} | {sl.median:.2f} /s | {sl.median / src.median:.2f} | "
                  f"{sl.largest:.3f} | {sl.largest / src.largest:.2f} |", flush=True)


def output_slide(takes, out, contacts, toes):
    pos = forward_kinematics(takes.skeleton, np.array(out.trans), np.array(out.rot))[0]
    planted = np.array([contacts[a][f] for a, f in out.frames])
    return slide([(pos[:, toes], planted)], takes.motions[0].fps)


def stick_step(fps: float):
    """The generated stick: forward for 3 s, then pushed right (and held)."""
    step = int(3 * fps)
    return step, (lambda f: (0.0, 1.0) if f < step else (1.0, 0.0))


def root_facing_of(takes) -> np.ndarray:
    return np.degrees(np.unwrap(facing(takes.rot[0][:, 0])))


def root_facing(out) -> np.ndarray:
    return np.degrees(np.unwrap(facing(np.array([r[0] for r in out.rot]))))


def turn_latency(out, step: int, fps: float, top_rate: float) -> tuple[float, float]:
    """Seconds from the stick's step until the root turns right at half the capture's top
    turn rate (``top_rate``, degrees a second), and until it has turned 10 degrees."""
    yaw = root_facing(out)[step:]
    rate = -np.diff(yaw) * fps
    onset = np.flatnonzero(rate >= top_rate / 2)
    ten = np.flatnonzero(yaw - yaw[0] <= -10.0)
    return ((onset[0] + 1) / fps if onset.size else float("inf"),
            ten[0] / fps if ten.size else float("inf"))


def transition_jerk(out, fps: float) -> float:
    """Median over transitions of the root's largest jerk (units/s^3) within 3 frames."""
    root = np.array([t[0] for t in out.trans])
    jerk = np.linalg.norm(np.diff(root, 3, axis=0), axis=1) * fps ** 3
    at = [jerk[max(0, t - 4):t + 3].max() for t, *_ in out.transitions if 4 <= t < len(jerk)]
    return float(np.median(at)) if at else 0.0


def matching_table() -> None:
    """Motion matching against the graph on the walker fixture, one generated stick stream:
    search time (CPU, and on the capture tiled to 20k frames beside a brute-force scan and a
    read of the feature array), turn latency, path RMS, foot slide, root jerk at jumps."""
    text, _ = walker()
    takes = Takes.load([parse_bvh(text)])
    fps = takes.motions[0].fps
    step, stick = stick_step(fps)
    frames = int(8 * fps)
    planting = foot_planter(takes)
    toes = [f.toe for f in planting[0].rule.feet]
    top_rate = float(np.percentile(np.abs(np.diff(root_facing_of(takes))), 99) * fps)
    src_jerk = np.linalg.norm(np.diff(takes.trans[0][:, 0], 3, axis=0), axis=1) * fps ** 3
    rows = {}
    graph = build_graph(takes, 10)
    w = Walker(graph, 0)
    driver = StickDriver(w, 60, 15, np.random.default_rng(0))
    cpu = []
    while len(w.out.frames) < frames:
        t0 = time.process_time()
        driver.step(stick(len(w.out.frames)))
        cpu.append(time.process_time() - t0)
    w.out.truncate(frames)
    rows["graph"] = (w.out, cpu)
    m = Matcher(build_database(takes))
    match_walk(m, frames, stick_heading(stick))
    rows["matching"] = (m.out, m.search_seconds)
    print(f"\nmotion matching against the graph: walker fixture ({takes.nodes} frames, "
          f"{fps:.0f} fps), stick forward 3 s then right; source root jerk 99th percentile "
          f"{np.percentile(src_jerk, 99):.0f} units/s^3, top turn rate {top_rate:.0f} deg/s")
    print("| method | search (median) | turning at half the top rate / 10 deg turned, after "
          "the step | jumps | root jerk at "
          "jumps (median) | planted slide before / after planting (source) |")
    print("| --- | --- | --- | --- | --- | --- |")
    src = slide([(takes.positions[0][:, toes], planting[1][0])], fps)
    for name, (out, times) in rows.items():
        before = output_slide(takes, out, planting[1], toes)
        foot_planter(takes)[0].plant_output(out, planting[1])
        after = output_slide(takes, out, planting[1], toes)
        unit = "ms a commit" if name == "graph" else "us"
        scale = 1e3 if name == "graph" else 1e6
        print(f"| {name} | {np.median(times) * scale:.0f} {unit} | "
              "{:.2f} s / {:.2f} s | ".format(*turn_latency(out, step, fps, top_rate)) +
              f"{len(out.transitions)} | "
              f"{transition_jerk(out, fps):.0f} | {before.median:.1f} / {after.median:.1f} "
              f"units/s ({src.median:.1f}) |", flush=True)
    print("\npaths of 24 m (RMS / arrival as % of the length, time taken)")
    print("| path | graph | matching |")
    print("| --- | --- | --- |")
    for name in ("arc", "s", "zigzag"):
        path = GroundPath(shape(name, 2400.0))
        w = Walker(graph, 0)
        fit_path(w, path, 9000, 60, 15)
        m = Matcher(build_database(takes))
        follow_path(m, path, 9000)
        cells = []
        for out in (w.out, m.out):
            root = np.array([t[0][[0, 2]] for t in out.trans])
            err = path.errors(root)[1]
            cells.append(f"{np.sqrt((err ** 2).mean()) * 100 / path.length:.1f} / "
                         f"{np.linalg.norm(root[-1] - path.points[-1]) * 100 / path.length:.1f}% "
                         f"in {len(root) / fps:.1f} s")
        print(f"| {name} | {cells[0]} | {cells[1]} |", flush=True)
    search_floor(takes)


def search_floor(takes) -> None:
    """One KD search on the capture tiled to 20k frames, against the brute-force scan of every
    frame's features and a plain read of the feature array (the floor of any scan)."""
    horizon = int(round(HORIZONS[-1] * takes.motions[0].fps))
    copies = -(-20_000 // (takes.nodes - horizon - 1))  # 20k frames that can be matched
    tiled = Takes.load(list(takes.motions) * copies)
    db = build_database(tiled)
    m = Matcher(db)
    stick = stick_step(db.fps)[1]
    match_walk(m, 600, stick_heading(stick))  # real queries: the pose and the stick's spring
    queries = []
    m2 = Matcher(db)
    for f in range(600):
        if f % m2.every == 0:
            queries.append(m2.query(m2.heading() - np.arctan2(*stick(f))))
        m2.advance(m2.heading() - np.arctan2(*stick(f)))
    norm = db.normalise(db.raw[db.index])
    reps = max(1, 3000 // len(queries))
    t0 = time.process_time()
    for _ in range(reps):
        for q in queries:
            db.search(q)
    kd = (time.process_time() - t0) / (reps * len(queries))
    t0 = time.process_time()
    for q in queries[:50]:
        int(np.argmin(((norm - q) ** 2).sum(axis=1)))
    brute = (time.process_time() - t0) / 50
    t0 = time.process_time()
    for _ in range(50):
        norm.sum()
    read = (time.process_time() - t0) / 50
    print(f"\nsearch on {len(db.index):,} frames ({copies} copies of the capture, "
          f"{norm.shape[1]} features), CPU time per search")
    print("| KD-tree (cKDTree) | brute-force scan | one read of the features (floor of a scan) "
          "| KD / read |")
    print("| --- | --- | --- | --- |")
    print(f"| {kd * 1e6:.0f} us | {brute * 1e6:.0f} us | {read * 1e6:.0f} us | "
          f"{kd / read:.2f} |", flush=True)


if __name__ == "__main__":
    main()
