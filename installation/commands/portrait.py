"""``portrait``: a clip with depth as a 3D video portrait, its texture (its regions too) drawn
as a surface that a controller's stick looks around; ``--masks-out`` writes its depth matte."""
from __future__ import annotations

import argparse
import itertools
import os
import sys
from contextlib import ExitStack
from functools import lru_cache

import numpy as np

from installation.commands import (
    HelpFormatter,
    cannot_write,
    number,
    output_folder,
    output_video,
)
from installation.commands.options import (
    CONTROLLER_SPECS,
    add_controller,
    add_seed,
    add_texture_options,
    add_window,
    frame_steering,
    params_from,
)
from installation.commands.texture import check_recording
from installation.errors import UserError
from installation.regions.region import MAX_FEATHER_PX

DEFAULT_FRAMES = 300  # of a video (--out): 10 s at 30 fps
MAX_FRAMES = 1_000_000
MESH_CACHE = 64  # source frames whose mesh depth is kept (a texture revisits its frames)
PIVOT_SAMPLES = 16  # frames the subject's depth is taken from


def clip_folder(path: str) -> tuple[str, str]:
    """(folder, video) of a library clip given as its folder or its video.avi; a clip without
    depth (a plain video file included) is refused in one line that says what to do."""
    from capture.depth_frames import NoDepth, require_depth
    from capture.partial import META, VIDEO
    if os.path.isdir(path):
        folder = path
    elif os.path.isfile(path):
        folder = os.path.dirname(os.path.abspath(path))
        if os.path.basename(path) != VIDEO or not os.path.isfile(os.path.join(folder, META)):
            raise NoDepth(f"{path}: a plain video has no depth: record it with an OAK camera "
                          "([camera] depth = true) and give the clip's folder")
    else:
        raise UserError(f"{path}: no such clip; give a clip folder of the library")
    require_depth(folder)
    return folder, os.path.join(folder, VIDEO)


def read_depths(folder: str, count: int):
    """Depth frames 0 .. count-1 of the clip, one at a time."""
    from capture.depth_frames import read_depth
    for i in range(count):
        yield read_depth(folder, i)


def subject_depth(folder: str, frames: int, depth_range: tuple[int, int] | None) -> float | None:
    """The depth the camera orbits: the middle of the given range, or of the nearest body's box
    over a few frames spread through the clip (None when nobody is found)."""
    if depth_range is not None:
        return (depth_range[0] + depth_range[1]) / 2
    from capture.depth_frames import read_depth
    from installation.depth.box import subject_range
    picks = np.unique(np.linspace(0, frames - 1, min(frames, PIVOT_SAMPLES)).astype(int))
    boxes = [b for b in (subject_range(read_depth(folder, int(i))) for i in picks) if b]
    return float(np.median([(lo + hi) / 2 for lo, hi in boxes])) if boxes else None


def write_mattes(folder: str, frames: np.ndarray, depth_range, out: str) -> list[np.ndarray]:
    """The clip's depth mattes (each frame voted with its neighbours), written to ``out``."""
    from installation.commands.progress import StageProgress
    from installation.depth.matte import depth_mattes
    from installation.regions.mask_files import write_masks
    bar = StageProgress(f"matting {len(frames)} frames")
    try:
        mattes = depth_mattes(frames, read_depths(folder, len(frames)), depth_range, bar)
    finally:
        bar.close()
    written = write_masks(out, mattes)
    print(f"wrote {written} masks to {out}", file=sys.stderr)
    return mattes


def view_source(args: argparse.Namespace, fps: float, offline: bool):
    """(controller, view(t)): the view of output frame t, from ``--view`` and the stick read at
    t / fps (the frame count is the clock, offline and live)."""
    from installation.depth.orbit import Orbit, parse_view
    orbit = Orbit(fps, rest=parse_view(args.view) if args.view else (0.0, 0.0))
    controller, steering = frame_steering(args.controller or "none", fps,
                                          threaded=False if offline else None)
    return controller, lambda t: orbit.step(steering(t).vector)


def run_portrait(args: argparse.Namespace) -> int:
    from installation.depth.box import parse_depth_range
    if args.monitor is not None and not args.fullscreen:
        raise UserError(f"--monitor {args.monitor}: picks the monitor for --fullscreen; add "
                        "--fullscreen, or leave --monitor out for a window")
    if not args.out and not os.environ.get("DISPLAY"):
        raise UserError("no display: the portrait needs a screen (DISPLAY is unset); render it "
                        "to a file with --out VIDEO instead")
    depth_range = parse_depth_range(args.depth_range) if args.depth_range else None
    if args.view:
        from installation.depth.orbit import parse_view
        parse_view(args.view)
    if args.controller and args.controller != "none":
        check_recording(args.controller)
    folder, video = clip_folder(args.clip)
    from capture.depth_frames import depth_count
    from capture.library import read_clip
    from installation.commands.clip_analysis import load_and_analyze
    declared = read_clip(folder).frames  # before the analysis: a refusal comes at once
    if depth_count(folder) < declared:
        raise UserError(f"{args.clip}: {declared} video frames but {depth_count(folder)} "
                        "depth frames; its depth is incomplete: record the clip again")
    tex = load_and_analyze(video, params_from(args))
    frames = tex.clip.frames
    mattes = write_mattes(folder, frames, depth_range, args.masks_out) if args.masks_out else None
    pivot = subject_depth(folder, len(frames), depth_range)
    count = args.frames or (DEFAULT_FRAMES if args.out else None)
    shown = draw_portrait(args, folder, tex, pivot, count, outline(args, depth_range, mattes))
    print(f"portrait: {shown} frames of {args.clip}", file=sys.stderr)
    return 0


def outline(args: argparse.Namespace, depth_range, mattes: list[np.ndarray] | None):
    """``matte_of(frame, colour, depth)``: the soft matte the portrait's outline follows
    (``--outline matte``; the clip's mattes when ``--masks-out`` made them, else the frame's
    own, made when the frame is first shown), or None to draw the torn depth mesh."""
    if args.outline == "depth":
        return None
    from installation.depth.matte import portrait_matte, soft_matte

    def matte_of(i: int, colour: np.ndarray, depth: np.ndarray) -> np.ndarray:
        if mattes is not None:
            return soft_matte(colour, mattes[i])
        return portrait_matte(colour, depth, depth_range)
    return matte_of


def texture_layers(args: argparse.Namespace, tex, count: int | None):
    """What the renderer draws at each output frame: one region's layer (the whole picture)
    per frame, for ever when ``count`` is None."""
    from installation.offline.synth import SynthOptions, make_player
    from installation.runtime.layers import layer_for
    from installation.texture.player import iterate_steps
    analysis = tex.playing
    player = make_player(analysis, SynthOptions(frames=count or 1, seed=args.seed))
    steps = iterate_steps(player, args.crossfade, analysis.n)
    if count is not None:
        steps = itertools.islice(steps, count)
    return ([layer_for(step, "crossfade")] for step, _ in steps)


def region_layers(args: argparse.Namespace, tex, count: int):
    """(layers per output frame, masks): the background and each region's own texture, as
    ``synth --regions`` plays them."""
    from dataclasses import replace

    from installation.commands.texture import pick_regions
    from installation.offline.synth import SynthOptions, synthesize_clip
    from installation.regions.textures import analyze_regions, background_steps, region_masks
    from installation.runtime.layers import layer_for
    frames = tex.clip.frames
    regions = pick_regions(args.regions, frames)
    textures = analyze_regions(frames, regions, params_from(args))
    options = SynthOptions(frames=count, seed=args.seed, crossfade=args.crossfade)
    steps = [background_steps(args.background, count, frames,
                              synthesize_clip(tex.playing, options))]
    steps += [synthesize_clip(t.analysis, replace(options, seed=args.seed + t.region.id)).steps
              for t in textures]
    layers = ([layer_for(s[t], "crossfade", r) for r, s in enumerate(steps)]
              for t in range(count))
    return layers, region_masks(regions, (frames.shape[2], frames.shape[1]))


def open_output(path: str, fps: float, size: tuple[int, int]):
    """The video file ``--out`` names; a path that cannot be written is one line."""
    import render
    try:
        return render.VideoFileOutput(path, fps=fps, size=size)
    except OSError as exc:
        raise cannot_write("--out", path, exc) from None


def draw_portrait(args: argparse.Namespace, folder: str, tex, pivot: float | None,
                  count: int | None, matte_of=None) -> int:
    """Play the clip's texture as a portrait into ``--out`` or a window; the frames drawn.

    One region: the portrait crossfades the two frames itself (colours, depths and, with
    ``matte_of``, mattes). With regions the flat renderer composites the colour picture at the
    source's size, the depth is composited the same way, and the portrait draws the two as the
    torn depth mesh (a composited picture has no matte of its own)."""
    import render
    from capture.depth_frames import read_depth
    from installation.commands.progress import StageProgress
    from installation.depth.composite import composite_depth
    from render.portrait_mesh import PortraitRenderer
    frames, fps = tex.clip.frames, tex.clip.fps
    size = (frames.shape[2], frames.shape[1])
    masks = None
    if args.regions:
        count = count or DEFAULT_FRAMES
        layer_lists, masks = region_layers(args, tex, count)
    else:
        layer_lists = texture_layers(args, tex, count)
    controller, view = view_source(args, fps, offline=bool(args.out))
    context = render.create_context(headless=bool(args.out), fullscreen=args.fullscreen,
                                    monitor=args.monitor, size=size)
    depth_of = lru_cache(MESH_CACHE)(lambda i: read_depth(folder, i, size))
    with ExitStack() as stack:
        for part in (context, controller):
            stack.enter_context(part)
        portrait = stack.enter_context(PortraitRenderer(
            context, size, size if args.out else None, step=args.mesh_step, pivot_mm=pivot))
        if matte_of is not None and pivot is not None:  # the wall the visitor hid, as others saw it
            from installation.depth.background import clip_background, spread
            portrait.set_behind(*clip_background(((frames[i], depth_of(i))
                                                  for i in spread(len(frames))), pivot))
        mesh = lru_cache(MESH_CACHE)(lambda i: portrait.prepare(depth_of(i)) if matte_of is None
                                     else portrait.prepare(depth_of(i), matte_of(
                                         i, frames[i], depth_of(i)), frames[i]))
        if masks is not None:  # the colour picture at the source's size, for the portrait
            flat = stack.enter_context(render.Renderer(
                context, size, size, frame_provider=lambda c, i: frames[i],
                cache_bytes=MESH_CACHE * size[0] * size[1] * 4))
            flat.set_regions(masks, feather_px=args.feather)
        out = open_output(args.out, fps, size) if args.out else render.WindowOutput(context, fps)
        bar = StageProgress(f"drawing {count} frames", enabled=bool(args.out))
        with out:
            t = 0
            for t, layers in enumerate(layer_lists, 1):
                bar("drawing", t, count)
                if masks is None:
                    layer = layers[0]
                    b = layer.b[1] if layer.b is not None else None
                    portrait.draw(frames[layer.a[1]], mesh(layer.a[1]),
                                  None if b is None else frames[b],
                                  None if b is None else mesh(b), layer.weight, view(t - 1))
                else:
                    flat.draw(layers)
                    depth = composite_depth(
                        [(masks[x.region], x.a[1], None if x.b is None else x.b[1], x.weight)
                         for x in layers], depth_of)
                    portrait.draw(flat.output_texture, depth, view=view(t - 1))
                out.write(portrait)
                if getattr(out, "should_close", False):  # the viewer closed the window
                    break
        bar.close()
    if args.out:
        print(f"wrote {t} frames to {args.out}", file=sys.stderr)
    return t


def register(sub) -> None:
    p = sub.add_parser("portrait", help="a clip with depth as a 3D video portrait to look "
                                        "around with a controller", formatter_class=HelpFormatter)
    p.add_argument("clip", help="a library clip folder recorded with depth (or its video.avi)")
    p.add_argument("--frames", type=number(int, 1, MAX_FRAMES), default=None, metavar="N",
                   help=f"output frames (default: {DEFAULT_FRAMES} with --out; a window plays "
                        "until it is closed)")
    p.add_argument("--view", metavar="YAW,PITCH", default=None,
                   help="the view in degrees (yaw > 0: from the right, pitch > 0: from above); "
                        "with --controller, where the view drifts back to when the stick is "
                        "let go (default: 0,0, the camera's own; a negative yaw as -8,0)")
    add_controller(p, f"orbit with a game controller's stick: {CONTROLLER_SPECS} (output frame "
                      "t reads it at t / fps)")
    add_seed(p, "seed of the texture's random walk")
    p.add_argument("--crossfade", type=number(int, 0, 1000), default=3, metavar="K",
                   help="frames of crossfade after each jump (colour and depth; 0: cuts)")
    p.add_argument("--out", type=output_video, metavar="VIDEO",
                   help="render to a video file (.avi, .mp4, .mkv) instead of a window")
    add_window(p, monitor="monitor index (0, 1, ...) or name (or part of it), with --fullscreen")
    p.add_argument("--depth-range", metavar="A:B", default=None,
                   help="the subject's depths in millimetres (default: the nearest body); the "
                        "camera orbits their middle")
    p.add_argument("--masks-out", type=output_folder, metavar="DIR", default=None,
                   help="write the depth matte: one 8-bit PNG per source frame, NNNNNN.png, "
                        "255 = subject")
    p.add_argument("--regions", metavar="auto|MASKS", default=None,
                   help="loop parts of the picture independently, as synth does: auto (from "
                        "motion), PNG masks (comma-separated) or a .json/.toml region file")
    p.add_argument("--background", choices=("still", "texture"), default="still",
                   help="with --regions: what the static background shows")
    p.add_argument("--feather", type=number(float, 0, MAX_FEATHER_PX), default=6.0,
                   metavar="PX", help="with --regions: soft edge of the region masks' colour, "
                                      "in pixels (their depth is cut hard)")
    p.add_argument("--outline", choices=("matte", "depth"), default="matte",
                   help="matte: the subject cut by its colour matte (anti-aliased, outliers "
                        "culled) before the background filled in and extended past the "
                        "picture's edges; depth: the mesh torn at the depth's own jumps "
                        "(faster: no matte; ragged and with nothing behind from the side; "
                        "what --regions draws)")
    p.add_argument("--mesh-step", type=number(int, 1, 64), default=None, metavar="PX",
                   help="a mesh vertex every PX pixels (default: a picture's width / 160, "
                        "from 2 to 8)")
    add_texture_options(p, target=False)
    p.set_defaults(handler=run_portrait)
