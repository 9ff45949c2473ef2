"""``motion``: Motion Graphs on BVH takes: random walks, path fitting, steering, BVH out."""
from __future__ import annotations

import argparse
import json
import os

import numpy as np

from installation.commands import HelpFormatter, number, output_file, output_video, writing_out
from installation.commands.options import (
    CONTROLLER_SPECS,
    OFFLINE_CLOCK,
    add_controller,
    add_seed,
    add_window,
    frame_steering,
)
from installation.controllers.device_spec import parse_controller_spec
from installation.errors import UserError
from installation.files import read_json
from installation.motion.blend import Takes
from installation.motion.bvh import forward_kinematics, read_bvh, write_bvh
from installation.motion.graph import build_graph
from installation.motion.ik import foot_planter
from installation.motion.matching import (
    MatchDriver,
    Matcher,
    follow_path,
    match_walk,
    stick_heading,
)
from installation.motion.matching_features import build_database
from installation.motion.path import Path, StickDriver, fit_path, steer_walk, style_shares
from installation.motion.synthesis import Walker, output_motion, random_walk

MAX_FRAMES = 1_000_000
MAX_COORD = 1e9  # of a path point: far beyond any room, well short of overflowing a square
HORIZON_SECONDS = 2.0  # path search: walks this far ahead ...
COMMIT_SECONDS = 0.5  # ... of which this much is kept before searching again


def load_takes(paths: list[str]) -> Takes:
    motions = [read_bvh(p) for p in paths]
    for m in motions:
        if m.frames < 2:
            raise UserError(f"{m.name} has {m.frames} frame(s); a motion graph needs a take "
                            f"of at least a window's length")
        root = m.skeleton.joints[0]
        if sorted(c for c in root.channels if c.endswith("position")) != \
                ["Xposition", "Yposition", "Zposition"]:
            raise UserError(f"{m.name}: the root {root.name!r} has no X, Y and Z position "
                            f"channels; the graph places the root on the ground")
        for j in m.skeleton.joints:
            if len(j.rotation_order) not in (0, 3):
                raise UserError(f"{m.name}: joint {j.name!r} has {len(j.rotation_order)} "
                                f"rotation channels; synthesis needs 0 or 3 per joint")
    return Takes.load(motions)


def read_path(path: str) -> Path:
    doc = read_json(path, 'a PATH.json ({"points": [[x, z], ...]})')
    try:
        points = np.asarray(doc["points"], np.float64)
    except (KeyError, TypeError, ValueError, RecursionError):
        raise UserError(f"{path} is not {{\"points\": [[x, z], ...]}}; fix the path file") \
            from None
    if points.ndim != 2 or points.shape[1] != 2 or not np.isfinite(points).all():
        raise UserError(f"{path}: points must be finite [x, z] pairs")
    if np.abs(points).max(initial=0) > MAX_COORD:  # squared distances overflowed near 1e154
        raise UserError(f"{path}: points must lie within {MAX_COORD:g} of the origin (in the "
                        "takes' units); fix the path file")
    if len(points) < 2:
        raise UserError(f"{path} has {len(points)} point(s); a path needs at least 2")
    styles = doc.get("styles", [])
    form = '"styles" must be [[from_point, "style"], ...]'
    if not isinstance(styles, list) or not all(
            isinstance(e, list) and len(e) == 2 and type(e[0]) is int and isinstance(e[1], str)
            and e[1] for e in styles):
        raise UserError(f"{path}: {form}, each a point index and a take's style label")
    froms = [e[0] for e in styles]
    if any(not 0 <= k < len(points) - 1 for k in froms) or froms != sorted(set(froms)):
        raise UserError(f"{path}: {form}, from_point ascending, each one of points 0 to "
                        f"{len(points) - 2} (a segment's start)")
    return Path(points, styles=[tuple(e) for e in styles])


def take_styles(args: argparse.Namespace) -> list[str]:
    """A style label per take: ``--style`` once per BVH, in order, else each file's name
    without its folder and suffix."""
    if not args.style:
        return [os.path.splitext(os.path.basename(p))[0] for p in args.bvh]
    if len(args.style) != len(args.bvh):
        raise UserError(f"--style given {len(args.style)} time(s) for {len(args.bvh)} BVH "
                        f"take(s); give one per take, in the order of the takes")
    return list(args.style)


def stick_reader(spec: str, fps: float):
    """(controller, stick(t)): the heading output frame t reads (offline, as synth does)."""
    ctl, steering = frame_steering(spec, fps)
    return ctl, lambda t: steering(t).heading


def run_motion(args: argparse.Namespace) -> int:
    if args.play and args.path:
        raise UserError("--play is steered by --controller as it plays; --path is followed "
                        "offline: give one of them")
    takes = load_takes(args.bvh)
    fps = takes.motions[0].fps
    k = max(2, int(round(args.window * fps)))
    if min(takes.frames(t) for t in range(len(takes.motions))) < 2 * k + 2:
        raise UserError(f"a take is shorter than two windows of {k} frames; give longer takes "
                        f"or a shorter --window")
    path = read_path(args.path) if args.path else None
    styles = take_styles(args)
    if path is not None and path.styles:
        missing = sorted({label for _, label in path.styles} - set(styles))
        if missing:
            raise UserError(f"{args.path} asks for style(s) {', '.join(missing)}, which no take "
                            f"has (the takes': {', '.join(dict.fromkeys(styles))}); label the "
                            f"takes with --style, one per BVH")
        if args.method == "matching":
            raise UserError(f"{args.path} names styles, which --method graph fits; matching "
                            f"follows the points only")
    steered = parse_controller_spec(args.controller).steers
    if steered:  # a bad recording or no such device, before the graph is built
        from installation.commands.texture import check_recording
        check_recording(args.controller)
    if args.method == "matching":
        walker = run_matching(takes, args, path, steered)
    else:
        walker = run_graph(takes, args, k, path, steered, styles)
    planting = foot_planter(takes)  # planted feet held through the transitions
    if planting is not None and not args.play:
        planting[0].plant_output(walker.out, planting[1])
    out = walker.out
    root = [[float(t[0][0]), float(t[0][2])] for t in out.trans]
    if args.bvh_out:
        write_bvh(args.bvh_out, output_motion(walker))
    if args.sequence_out:
        from installation.offline.synth import write_json
        names = [str(m.name) for m in takes.motions]
        write_json(args.sequence_out, {
            "fps": fps, "frames": [[names[a], f] for a, f in out.frames], "root": root,
            "transitions": [[t, [names[a], i], [names[b], j]] for t, (a, i), (b, j)
                            in out.transitions]})
    if args.out:
        from installation.offline.render_video import render_skeleton
        positions = forward_kinematics(takes.skeleton, np.array(out.trans), np.array(out.rot))[0]
        with writing_out(args.out):
            render_skeleton(positions, takes.skeleton.parents, args.out, fps,
                            names=[j.name for j in takes.skeleton.joints])
    summary = {"takes": len(takes.motions), "source_frames": takes.nodes,
               "method": args.method}
    if args.method == "matching":
        summary.update(searches=walker.searches, search_us_median=round(
            float(np.median(walker.search_seconds)) * 1e6, 1) if walker.search_seconds else 0.0)
    else:
        g = walker.g
        summary.update(window=k, candidates=g.candidates, transitions=len(g.transitions),
                       kept_fraction=round(g.kept_fraction, 4))
    summary.update(frames=len(out.frames), jumps=len(out.transitions))
    if path is not None:
        summary["path_rms"] = path_rms(path, np.array(root))
        if path.styles:  # per style stretch: its frames, and the share from that style's takes
            shares = style_shares(path, path.errors(np.array(root))[0], walker.frame_styles())
            summary["styles"] = [[label, n, round(share, 4)] for label, n, share in shares]
    if args.json:
        print(json.dumps(summary))
    else:
        for key, value in summary.items():
            print(f"{key}: {value}")
    return 0


def run_graph(takes: Takes, args: argparse.Namespace, k: int, path: Path | None,
              steered: bool, styles: list[str]) -> Walker:
    """The motion graph's walk: live (``--play``), along a path, steered, or random."""
    fps = takes.motions[0].fps
    graph = build_graph(takes, k)
    if not graph.transitions:
        raise UserError("no transition passed the distance and smoothness checks, so the graph "
                        "has no loop to walk; give longer or more varied takes")
    walker = Walker(graph, int(np.flatnonzero(graph.keep)[0]), styles)
    horizon, commit = int(HORIZON_SECONDS * fps), int(COMMIT_SECONDS * fps)
    rng = np.random.default_rng(args.seed)
    if args.play:
        from installation.commands.motion_play import play_live
        # a search has half a commit's play time: the next commit is ready before it is due
        driver = StickDriver(walker, horizon, commit, rng, search_seconds=COMMIT_SECONDS / 2)
        play_live(walker, args.frames, driver, args.controller, fps, foot_planter(takes),
                  fullscreen=args.fullscreen, monitor=args.monitor)
    elif path is not None:
        fit_path(walker, path, args.frames, horizon, commit)
    elif steered:
        ctl, stick = stick_reader(args.controller, fps)
        with ctl:
            steer_walk(walker, args.frames, stick, horizon, commit, rng)
    else:
        random_walk(walker, args.frames, rng)
    return walker


def run_matching(takes: Takes, args: argparse.Namespace, path: Path | None,
                 steered: bool) -> Matcher:
    """Motion matching: live (``--play``), along a path, steered, or walking on the way it
    faces."""
    matcher = Matcher(build_database(takes))
    if args.play:
        from installation.commands.motion_play import play_live
        play_live(matcher, args.frames, MatchDriver(matcher), args.controller,
                  takes.motions[0].fps, foot_planter(takes), fullscreen=args.fullscreen,
                  monitor=args.monitor)
    elif path is not None:
        follow_path(matcher, path, args.frames)
    elif steered:
        ctl, stick = stick_reader(args.controller, takes.motions[0].fps)
        with ctl:
            match_walk(matcher, args.frames, stick_heading(stick))
    else:
        match_walk(matcher, args.frames, lambda frame, m: None)
    return matcher


def path_rms(path: Path, root: np.ndarray) -> float:
    """RMS ground distance of the root to the path point at its progress (:meth:`Path.errors`)."""
    return float(np.sqrt((path.errors(root)[1] ** 2).mean()))


def register(sub) -> None:
    p = sub.add_parser("motion", help="Motion Graphs: synthesize motion capture from BVH takes",
                       formatter_class=HelpFormatter)
    p.add_argument("bvh", nargs="+", metavar="BVH", help="BVH takes of one skeleton")
    p.add_argument("--frames", type=number(int, 1, MAX_FRAMES), required=True, metavar="N",
                   help="output frames (at most; a path may end sooner)")
    add_seed(p, "random seed")
    p.add_argument("--path", metavar="PATH.json",
                   help='follow {"points": [[x, z], ...]} on the ground plane; an optional '
                        '"styles": [[from_point, "walk"], ...] asks for a take\'s style from '
                        'that point on')
    p.add_argument("--style", action="append", metavar="LABEL",
                   help="the style of a take, once per BVH in order (default: each file's "
                        "name without its suffix)")
    add_controller(p, f"steer the heading with a game controller: {CONTROLLER_SPECS} "
                      f"{OFFLINE_CLOCK}")
    p.add_argument("--method", choices=("graph", "matching"), default="graph",
                   help="graph: Motion Graphs (transitions found ahead, walks searched); "
                        "matching: motion matching (a feature search every 0.1 s, "
                        "inertialised blends)")
    p.add_argument("--window", type=number(float, 0, 10, above=True), default=1 / 3,
                   metavar="SECONDS", help="transition window (and blend) length")
    p.add_argument("--bvh-out", type=output_file, metavar="OUT.bvh", help="write the motion as BVH")
    p.add_argument("--sequence-out", type=output_file, metavar="SEQ.json",
                   help="write fps, frames [[file, frame]], root [[x, z]], transitions "
                        "[[t, [file, frame], [file, frame]]]")
    p.add_argument("--out", type=output_video, metavar="VIDEO",
                   help="render the motion as a stick figure on a ground grid, the camera "
                        "following the root (.avi, .mp4 or .mkv)")
    p.add_argument("--play", action="store_true",
                   help="play the motion live in a window, steered by --controller as it "
                        "plays (stops after --frames, or when the window closes)")
    add_window(p, fullscreen="with --play: full screen",
               monitor="with --play --fullscreen: the monitor, by index or name")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=run_motion)
