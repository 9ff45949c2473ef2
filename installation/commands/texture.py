"""``analyze`` (its run: :mod:`installation.commands.analyze`), ``synth`` and ``regions``: the
batch video-texture pipeline on one clip."""
from __future__ import annotations

import argparse
import os
import stat
import sys

import numpy as np

from installation.commands import HelpFormatter, number, output_file, output_video
from installation.commands.analyze import (
    random_play,
    rate_note,
    run_analyze,
    summary_rate,
    variety_line,
)
from installation.commands.options import (
    CONTROLLER_SPECS,
    OFFLINE_CLOCK,
    add_controller,
    add_seed,
    add_texture_options,
    params_from,
)
from installation.controllers.device_spec import parse_controller_spec
from installation.errors import UserError
from installation.regions.region import MAX_FEATHER_PX
from installation.texture.analysis import Analysis
from installation.texture.control import parse_span
from installation.texture.steering import target_ranges

MAX_FRAMES = 1_000_000  # 9 hours at 30 fps: the whole sequence is held before it is written
RATE_TOLERANCE = 0.2  # a realised jump rate this close to the asked one meets it (docs/quality.md)
RATE_RUNS = 32  # seeded runs of a run's length that measure its own sampling spread
RATE_RUN_FRAMES = 20000  # longer runs are measured on this many frames, the spread scaled


def run_rate_note(a: Analysis, frames: int, jumps: list[tuple[int, int, int]], seed: int,
                  note: str | None) -> str | None:
    """The one rate line of a plain random synth of ``frames`` frames with ``jumps``: the
    clip's own ``note`` (:func:`~installation.commands.analyze.rate_note`: it cannot give the
    asked rate, and plays at its own), and where the rate this run realised in its second half
    (what the summary prints) is off the rate it plays at by more than runs of its length
    spread and by more than RATE_TOLERANCE, that too, and why: a short run of a clip that
    mixes slowly realises another rate than a long one, and a clip whose good jumps cannot
    give the rate does so however long it plays. The spread is twice the standard deviation
    of the same second half over RATE_RUNS other seeds from the same start (never below one
    jump in that half: a count cannot say finer); it is measured only where the run is off by
    more than the tolerance, so a run that meets its rate costs nothing and says nothing."""
    fps, asked = a.params.fps, a.params.jump_rate
    if asked <= 0 or a.params.sigma is not None:  # no rate asked: sigma set the graph
        return note
    target = a.jump_rate if note else asked  # the note says what it plays at instead
    half = frames - frames // 2
    realised = sum(t >= frames // 2 for t, _, _ in jumps) * fps / half
    off = abs(realised - target)
    least = max(RATE_TOLERANCE * target, fps / half)
    if off <= least:
        return note
    length = min(frames, RATE_RUN_FRAMES)
    fallback = int(np.argmin(a.future.min_cost))
    rates = []
    for k in range(1, RATE_RUNS + 1):
        _, js = random_play(a.graph, length, seed=seed + k, fallback=fallback)
        rates.append(sum(t >= length // 2 for t, _, _ in js) * fps / (length - length // 2))
    mean = float(np.mean(rates))
    spread = 2 * float(np.std(rates)) * np.sqrt(length / frames)
    if off <= spread:
        return note
    run = f"this run realised {realised:.2g} jumps/s in its second half"
    if abs(a.jump_rate - target) > RATE_TOLERANCE * target:  # no note: the target is asked
        return (f"asked {asked:g} jumps/s, {run}: the clip cannot give it, its good jumps give "
                f"about {a.jump_rate:.2g} a second in the long run")
    short = (f"{run}, where runs of {frames} frames give {max(mean - spread, 0.0):.2g}-"
             f"{mean + spread:.2g} ({RATE_RUNS} other seeds) and long runs {a.jump_rate:.2g}: "
             f"the run is short against the clip's mixing; play longer or take another --seed")
    return f"{note}; {short}" if note else f"asked {asked:g} jumps/s, {short}"


def check_recording(controller: str) -> None:
    """A ``replay:FILE`` controller is read before the clip is analysed: a bad recording is
    refused at once, not after the analysis and its progress bar. So is a ``hidraw:`` path
    that is no device at all (a typo, a plain file): offline, it steered nothing, unsaid."""
    from installation.controllers.midi_recording import MidiRecording
    from installation.controllers.recording import Recording
    spec = parse_controller_spec(controller)
    if spec.kind == "replay":
        Recording.load(spec.file)
    elif spec.kind == "midi":
        MidiRecording.load(spec.file)
    elif spec.kind == "hidraw" and not (os.path.exists(spec.argument)
                                        and stat.S_ISCHR(os.stat(spec.argument).st_mode)):
        raise UserError(f"no HID device at {spec.argument}; run 'installation controllers' "
                        "to list them")


def region_choice(text: str) -> int | str:
    """An argparse ``type`` for ``--steer-region``: ``all`` or a region's number (0 is the
    whole picture); another word was a ValueError's traceback once a controller steered."""
    if text == "all":
        return text
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is neither a region's number nor all")
    return int(text)


def check_steer_region(steer, region_ids: list[int]) -> None:
    """--steer-region must name a region the clip has (0 is the whole picture)."""
    if steer is not None and steer.region is not None and steer.region not in [0, *region_ids]:
        raise UserError(f"--steer-region {steer.region}: the clip has regions "
                        f"{region_ids or 'none'}; give one of them, 0 or all")


def run_synth(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from installation.commands.clip_analysis import load_and_analyze
    from installation.offline.synth import (
        Steer,
        SynthOptions,
        region_document,
        sequence_document,
        synthesize_any,
        write_json,
    )
    options = SynthOptions(frames=args.frames, seed=args.seed, mode=args.mode,
                           crossfade=args.crossfade,
                           loop_range=parse_span(args.loop_range, "--loop-range", low=1)
                           if args.loop_range else None)
    steer, loaded = None, None
    if args.config:  # read even when nothing steers: a config that is not one is said at once
        from installation.runtime.config import load_config
        loaded = load_config(args.config)
    if parse_controller_spec(args.controller).steers:
        if args.target:
            raise UserError("--target and --controller both steer; give one of them")
        gallery = loaded.controller if loaded else None
        midi_map = (loaded.midi.map or None) if loaded else None
        mapping = gallery.mapping if gallery else None
        range_count = args.range_count or (gallery.range_count if gallery else 4)
        steer = Steer(args.controller, args.control or (mapping.mode if mapping else "direction"),
                      None if args.steer_region == "all" else int(args.steer_region),
                      ranges=tuple(parse_span(r, "--ranges") for r in args.ranges.split(","))
                      if args.ranges else None,
                      range_count=range_count, mapping=mapping, midi_map=midi_map)
        if not args.regions:
            check_steer_region(steer, [])
        check_recording(args.controller)
    params = params_from(args)
    picked = {}

    def check_regions(clip) -> None:
        if args.regions:
            picked["regions"] = pick_regions(args.regions, clip.frames)
            check_steer_region(steer, [r.id for r in picked["regions"]])

    # full-size frames are held only for what reads every pixel (regions, velocities), or to
    # render a clip whose frames cannot be read on demand (not intra-only)
    from capture.clip_file import open_clip
    with open_clip(args.clip) as reader:
        on_demand = reader.header.intra_only and not (args.regions or steer)
    tex = load_and_analyze(args.clip, params, target=args.target,
                           target_weight=args.target_weight, before_analysis=check_regions,
                           keep_frames=bool(args.regions or steer or (args.out and not on_demand)))
    note = rate_note(summary_rate(tex.playing), tex.playing)
    frames, fps, n = tex.clip.frames, tex.clip.fps, len(tex.clip)
    options = replace(options, within=tex.target)
    if steer is not None and steer.ranges is None and gallery and gallery.ranges:
        steer = replace(steer, ranges=tuple(target_ranges(
            n, fps, range_count, tuple((r.start, r.end) for r in gallery.ranges))))
    analysis = tex.analysis if steer else tex.playing
    seq = synthesize_any(frames, analysis, options, fps, steer, region_id=0)
    if steer is None and args.mode == "random" and not args.regions:
        note = run_rate_note(tex.playing, args.frames, seq.jumps, args.seed, note)
    if note:
        print(f"warning: {note}", file=sys.stderr)
    doc = sequence_document(seq, fps, mode=args.mode, seed=args.seed)
    region_steps, masks = [seq.steps], None
    if args.regions:
        from installation.regions.textures import analyze_regions, background_steps, region_masks
        regions = picked["regions"]
        textures = analyze_regions(frames, regions, params)
        seqs = [synthesize_any(frames, t.analysis, replace(options, seed=args.seed + t.region.id),
                               fps, steer, mask=t.region.mask, region_id=t.region.id)
                for t in textures]
        doc["regions"] = region_document(textures, seqs)
        doc["background"] = args.background
        region_steps = [background_steps(args.background, args.frames, frames, seq)]
        region_steps += [s.steps for s in seqs]
        masks = region_masks(regions, (frames.shape[2], frames.shape[1]))
    if args.sequence_out:
        write_json(args.sequence_out, doc)
    if args.out:
        from installation.offline.render_video import render_steps
        if on_demand:
            from installation.runtime.frames import FileFrames
            frames = FileFrames(args.clip, frames=n)
        try:
            written = render_steps(frames, region_steps, args.out, fps, masks=masks,
                                   transition=args.transition, feather_px=args.feather)
        finally:
            if on_demand:
                frames.close()
        print(f"wrote {written} frames to {args.out}", file=sys.stderr)
    from installation.texture.variety import play_variety
    v = play_variety(seq.frames, seq.jumps, n).to_dict()
    v["jump_rate"] *= fps
    print(f"synthesized {len(seq.steps)} frames with {len(seq.jumps)} jumps; second half: "
          f"{variety_line(v)}", file=sys.stderr)
    return 0


def pick_regions(spec: str, frames: np.ndarray):
    from installation.regions.detect import find_regions
    from installation.regions.mask_files import regions_from_config
    if spec == "auto":
        regions = find_regions(frames)
        if not regions:
            raise UserError("no moving region found in this clip; give masks instead of auto")
        return regions
    return regions_from_config(spec, (frames.shape[2], frames.shape[1]))


def run_regions(args: argparse.Namespace) -> int:
    from capture import load_clip
    from installation.commands.plot import regions_overlay
    if args.plot:
        from installation.commands.plot import check_image_path
        check_image_path(args.plot)
    clip = load_clip(args.clip)
    regions = pick_regions(args.masks or "auto", clip.frames)
    for r in regions:
        x, y, w, h = r.bbox
        print(f"region {r.id}: bbox x={x} y={y} w={w} h={h}, {int(r.mask.sum())} pixels")
    if args.plot:
        from installation.commands.plot import write_image
        from installation.regions.textures import still_frame
        write_image(args.plot, regions_overlay(clip.frames[still_frame(clip.frames)], regions))
    return 0


def register(sub) -> None:
    fmt = HelpFormatter
    p = sub.add_parser("analyze", help="analyse a clip: transitions, probabilities, loops",
                       formatter_class=fmt)
    p.add_argument("clip", help="video file")
    p.add_argument("--out", type=output_file, metavar="GRAPH.npz",
                   help="write the pruned graph as .npz")
    p.add_argument("--plot", type=output_file, metavar="PNG",
                   help="write D, P and the future cost as one PNG")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--incremental", action="store_true",
                   help="grow the graph frame by frame as a live recording does (the result "
                        "equals the batch analysis)")
    add_texture_options(p)
    p.set_defaults(handler=run_analyze)

    p = sub.add_parser("synth", help="synthesize an endless texture offline", formatter_class=fmt)
    p.add_argument("clip", help="video file")
    p.add_argument("--frames", type=number(int, 1, MAX_FRAMES), required=True,
                   help=f"output frames to synthesize (at most {MAX_FRAMES:,})")
    add_seed(p, "seed of the random walk")
    p.add_argument("--mode", choices=("random", "loop"), default="random",
                   help="random play, or the best video loop played forever")
    p.add_argument("--loop-range", metavar="A:B", default=None,
                   help="length range in frames for --mode loop (default: min gap .. 400)")
    p.add_argument("--crossfade", type=number(int, 0, 1000), default=3, metavar="K",
                   help="frames of crossfade after each jump (0: cuts)")
    p.add_argument("--transition", choices=("crossfade", "morph"), default="crossfade",
                   help="how the renderer blends a jump (morph warps along optical flow)")
    p.add_argument("--sequence-out", type=output_file, metavar="SEQ.json",
                   help="write the played sequence")
    add_controller(p, f"steer with a game controller: {CONTROLLER_SPECS}, or a recorded MIDI "
                      f"performance: midi:replay:FILE.jsonl {OFFLINE_CLOCK}")
    p.add_argument("--control", choices=("direction", "range"), default=None,
                   help="what the first stick steers: the direction of motion or the "
                        "target range of frames (default: the --config mapping's mode, else "
                        "direction)")
    p.add_argument("--ranges", metavar="A:B,C:D,...", default=None,
                   help="with --control range: the target frame ranges, picked left to right "
                        "by the stick (default: the --config ranges, else even parts)")
    p.add_argument("--range-count", type=number(int, 1, 16), default=None,
                   help="with --control range: how many even parts of the clip (default: "
                        "the --config range_count, else 4)")
    p.add_argument("--config", metavar="GALLERY.toml", default=None,
                   help="take the controller mapping and range targets from a gallery config's "
                        "[controller] section")
    p.add_argument("--out", type=output_video, metavar="VIDEO",
                   help="render the texture to a video file")
    p.add_argument("--steer-region", type=region_choice, default="all", metavar="ID|all",
                   help="with --regions: which region the controller steers")
    p.add_argument("--regions", metavar="auto|MASKS", default=None,
                   help="loop parts of the picture independently: auto (from motion), PNG "
                        "masks (comma-separated) or a .json/.toml region file")
    p.add_argument("--background", choices=("still", "texture"), default="still",
                   help="with --regions: what the static background shows")
    p.add_argument("--feather", type=number(float, 0, MAX_FEATHER_PX), default=6.0, metavar="PX",
                   help="with --regions: soft edge of region masks, in pixels")
    add_texture_options(p)
    p.set_defaults(handler=run_synth)

    p = sub.add_parser("regions", help="show the regions found in a clip", formatter_class=fmt)
    p.add_argument("clip", help="video file")
    p.add_argument("--masks", default=None, metavar="MASKS",
                   help="PNG masks or a region file instead of finding regions from motion")
    p.add_argument("--plot", type=output_file, metavar="PNG",
                   help="draw the regions over a frame of the clip")
    p.set_defaults(handler=run_regions)
