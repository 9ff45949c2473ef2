"""``sprite``: a subject filmed over a still background becomes a sprite that a controller, a
target point or a wander moves over a canvas (video-based animation)."""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

from installation.commands import HelpFormatter, number, output_file, output_folder, output_video
from installation.commands.options import (
    CONTROLLER_SPECS,
    OFFLINE_CLOCK,
    add_controller,
    add_seed,
    add_texture_options,
    frame_steering,
    params_from,
)
from installation.commands.progress import StageProgress
from installation.commands.texture import check_recording
from installation.errors import UserError
from installation.sprites.sprite_distance import FEATURE_WIDTH

MAX_FRAMES = 1_000_000
MAX_SIDE = 8192  # of the canvas, as every picture side


def parse_point(text: str, what: str) -> tuple[float, float]:
    """'X,Y' -> (x, y), two finite numbers."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{what} {text!r} must look like X,Y (two numbers, pixels)") from None
    if not (np.isfinite(x) and np.isfinite(y)):
        raise UserError(f"{what} {text!r} must be two finite numbers")
    return x, y


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size {text!r} must look like WxH (two whole numbers)") from None
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
        raise UserError(f"--size {text}: each side must be 1 to {MAX_SIDE:,} pixels")
    return w, h


def on_canvas(point, size, what: str) -> None:
    w, h = size
    if not (0 <= point[0] <= w and 0 <= point[1] <= h):
        raise UserError(f"{what} {point[0]:g},{point[1]:g} lies off the {w}x{h} canvas; give a "
                        f"point with 0 <= X <= {w} and 0 <= Y <= {h}")


def clip_video(path: str) -> str:
    """The video of CLIP: the file itself, or a library clip folder's video."""
    from capture.partial import VIDEO
    return os.path.join(path, VIDEO) if os.path.isdir(path) else path


def folder_masks(folder: str, count: int):
    """``NNNNNN.png`` for every frame from 000000, honoured exactly: (index, size) -> mask,
    read one at a time (at the clip's size, or refused)."""
    from pathlib import Path

    from installation.regions.mask_files import read_mask
    names = sorted(p.name for p in Path(folder).glob("*.png"))
    want = [f"{i:06d}.png" for i in range(count)]
    if names != want:
        raise UserError(f"--matte {folder}: {len(names)} masks for {count} frames; give one "
                        f"NNNNNN.png per frame, 000000.png to {count - 1:06d}.png")
    return lambda i, size: read_mask(Path(folder) / want[i], size)


def depth_folder(clip: str) -> str:
    """The library folder of a clip recorded with depth; without depth, the one line says what
    else a sprite's matte can be (a portrait has no other way)."""
    from capture.depth_frames import NoDepth
    from installation.commands.portrait import clip_folder
    try:
        return clip_folder(clip)[0]
    except NoDepth as exc:
        raise NoDepth(f"{exc}, or give --matte background or a folder of NNNNNN.png masks") \
            from None


def depth_masks(clip: str, video: str, count: int):
    """The depth matte of a library clip recorded with depth, (index, size) -> mask; one line
    when it has none. The depth matte steadies its subject box over the whole clip, so this
    holds the clip's frames at their own size (never at the sprite's scale)."""
    from capture import load_clip
    from installation.commands.portrait import read_depths
    from installation.depth.matte import depth_mattes
    folder = depth_folder(clip)
    frames = load_clip(video).frames
    bar = StageProgress(f"matting {len(frames)} frames")
    try:
        mattes = depth_mattes(frames, read_depths(folder, len(frames)), None, bar)
    finally:
        bar.close()
    del frames
    masks = [m > 127 for m in mattes]
    return lambda i, size: masks[i]


def mattes(args, video: str, sample):
    """(matte or None, masks(i, size) or None, the background plate, masks of a few frames
    spread over the clip) by the ``--matte`` asked for."""
    from installation.sprites.background_matte import BackgroundMatte, background_plate
    if args.matte == "background":
        matte = BackgroundMatte(sample.frames)
        return matte, None, matte.plate, [matte.raw(f)[0] for f in sample.frames]
    if args.matte == "depth":
        masks = depth_masks(args.clip, video, sample.count)
    elif os.path.isdir(args.matte):
        masks = folder_masks(args.matte, sample.count)
    else:
        what = "a file, not a folder" if os.path.exists(args.matte) else "no such folder"
        raise UserError(f"--matte {args.matte}: {what}; give background, depth or a folder of "
                        "NNNNNN.png masks")
    spread = np.unique(np.linspace(0, sample.count - 1, min(16, sample.count)).astype(int))
    return None, masks, background_plate(sample.frames), [masks(int(i), sample.size)
                                                          for i in spread]


def stick_reader(spec: str | None, fps: float):
    """(controller or None, stick(t)): output frame t reads the controller at t / fps; the
    stick as (x right, y down), length at most 1, or None at rest."""
    if not spec or spec == "none":
        return None, lambda t: None
    ctl, steering = frame_steering(spec, fps)
    return ctl, lambda t: steering(t).vector


def play(model, args, size, fps: float):
    """The played steps, one per output frame."""
    from installation.sprites.pilot import Pilot
    from installation.sprites.sprite_player import SpritePlayer
    player = SpritePlayer(model, size, start=args.start, seed=args.seed,
                          crossfade=args.crossfade)
    pilot = Pilot(player, seed=args.seed, target=args.target)
    ctl, stick = stick_reader(args.controller, fps)
    steps = [player.current()]
    bar = StageProgress(f"playing {args.frames} frames")
    try:
        for t in range(1, args.frames):
            steps.append(player.advance(pilot.want(stick(t))))
            bar("play", t + 1, args.frames)
    finally:
        bar.close()
        if ctl is not None:
            ctl.close()
    return steps


def sequence_document(steps, model, size, fps: float) -> dict:
    source = model.clip.source
    jumps = [[t, source(steps[t - 1].frame)[0], source(s.frame)[0]]
             for t, s in enumerate(steps) if t and s.jumped]
    return {"fps": fps, "size": list(size), "frames": [source(s.frame)[0] for s in steps],
            "positions": [[round(s.pos[0], 3), round(s.pos[1], 3)] for s in steps],
            "mirrored": [source(s.frame)[1] for s in steps], "jumps": jumps}


def render(steps, model, plate: np.ndarray, size, fps: float, path: str) -> int:
    import render as gl
    from installation.sprites.pond import sprite_draw
    from render.sprites import SpriteDraw, SpriteRenderer
    with gl.create_context(headless=True, size=size) as context:
        with SpriteRenderer(context, size, plate) as renderer:
            sheet = renderer.add_sheet(model.clip.crops)
            bar = StageProgress(f"rendering {len(steps)} frames")
            try:
                with gl.VideoFileOutput(path, fps=fps, size=size) as out:
                    for t, s in enumerate(steps):
                        renderer.draw([sprite_draw(SpriteDraw, sheet, model, s)])
                        out.write(renderer.read())
                        bar("render", t + 1, len(steps))
            finally:
                bar.close()
    return len(steps)


def run_sprite(args: argparse.Namespace) -> int:
    from installation.offline.synth import write_json
    from installation.regions.mask_files import write_masks
    from installation.sprites.extract import SpriteBuilder
    from installation.sprites.model import analyze_sprite
    from installation.sprites.sprite_source import (
        check_sprite_fits,
        clip_sprites,
        sample_clip,
        sprite_boxes,
        sprites_of,
    )
    if args.controller and args.controller != "none":
        if args.target:
            raise UserError("--target and --controller both steer; give one of them")
        check_recording(args.controller)
    if args.matte == "depth":  # a clip without depth is refused before it is decoded
        depth_folder(args.clip)
    params = params_from(args)
    video = clip_video(args.clip)
    decoding = StageProgress(f"decoding {os.path.basename(args.clip)}")
    try:
        sample = sample_clip(video, progress=decoding)
    finally:
        decoding.close()
    fps = sample.fps
    size = parse_size(args.size) if args.size else sample.size
    args.target = parse_point(args.target, "--target") if args.target else None
    args.start = parse_point(args.start, "--start") if args.start else None
    for point, what in ((args.target, "--target"), (args.start, "--start")):
        if point is not None:
            on_canvas(point, size, what)
    matte, masks, plate, spread = mattes(args, video, sample)
    boxes = sprite_boxes(spread)
    if len(boxes) and (boxes.max(axis=0) * args.scale >= size).any():
        w, h = boxes.max(axis=0) * args.scale
        raise UserError(f"the sprite is about {w:.0f}x{h:.0f} pixels at --scale "
                        f"{args.scale:g}; a {size[0]}x{size[1]} canvas cannot hold it (a "
                        f"larger --size, or a smaller --scale)")
    check_sprite_fits(args.clip, sample.count, boxes, args.scale, args.mirror)
    build = SpriteBuilder(fps, args.mirror, args.scale, what=args.clip,
                          frames_hint=sample.count)
    matting = StageProgress(f"matting {sample.count} frames")
    try:
        stream = clip_sprites(video, sample, build, matte, masks, progress=matting)
        write = (lambda ms: write_masks(args.masks_out, ms)) if args.masks_out else None
        sprites, written = sprites_of(build, stream, write)
    finally:
        matting.close()
    if args.masks_out:
        print(f"wrote {written} masks to {args.masks_out}", file=sys.stderr)
    bar = StageProgress(f"analysing {sprites.frames} sprite frames")
    try:
        model = analyze_sprite(sprites, params, args.directions, progress=bar)
    finally:
        bar.close()
    steps = play(model, args, size, fps)
    if args.sequence_out:
        write_json(args.sequence_out, sequence_document(steps, model, size, fps))
    if args.out:
        written = render(steps, model, plate, size, fps, args.out)
        print(f"wrote {written} frames to {args.out}", file=sys.stderr)
    jumps = sum(s.jumped for s in steps)
    print(f"played {len(steps)} frames of a {sprites.frames}-frame sprite repertoire with "
          f"{jumps} jumps", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("sprite", help="a filmed subject as a sprite steered over a canvas",
                       formatter_class=HelpFormatter)
    p.add_argument("clip", help="video file, or a library clip folder")
    p.add_argument("--frames", type=number(int, 1, MAX_FRAMES), required=True, metavar="N",
                   help="output frames")
    p.add_argument("--matte", default="background", metavar="background|depth|MASKS_DIR",
                   help="the sprite's matte: from the background plate, from the clip's depth, "
                        "or a folder of NNNNNN.png masks (255 = sprite), honoured exactly")
    add_controller(p, f"steer with a game controller: {CONTROLLER_SPECS} {OFFLINE_CLOCK}")
    p.add_argument("--target", metavar="X,Y", help="steer toward this canvas point")
    p.add_argument("--size", metavar="WxH", help="the canvas (default: the clip's size)")
    p.add_argument("--start", metavar="X,Y", help="where the sprite's centroid starts "
                                                  "(default: the canvas centre)")
    p.add_argument("--scale", type=number(float, 0.05, 8), default=1.0,
                   help="the sprite's size on the canvas per source pixel")
    p.add_argument("--mirror", action="store_true",
                   help="add every frame flipped left to right (twice the repertoire)")
    p.add_argument("--directions", type=number(int, 4, 64), default=16, metavar="K",
                   help="direction tables (the two nearest to the wanted direction blend)")
    p.add_argument("--crossfade", type=number(int, 0, 100), default=3, metavar="K",
                   help="frames of crossfade after each jump (0: cuts)")
    p.add_argument("--masks-out", type=output_folder, metavar="DIR",
                   help="write every source frame's matte as NNNNNN.png (8-bit, 255 = sprite)")
    p.add_argument("--sequence-out", type=output_file, metavar="SEQ.json",
                   help="write fps, size, frames, positions, mirrored and jumps per output frame")
    p.add_argument("--out", type=output_video, metavar="VIDEO",
                   help="render the sprite over the background plate (.avi, .mp4 or .mkv)")
    add_seed(p, "random seed")
    add_texture_options(p, target=False)
    p.set_defaults(handler=run_sprite, feature_width=FEATURE_WIDTH)
