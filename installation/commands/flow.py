"""``flow``: flow-based synthesis of a clip that streams (water, smoke), any length, on the GPU."""
from __future__ import annotations

import argparse
import json
import sys
from contextlib import ExitStack
from typing import TYPE_CHECKING

import numpy as np

from installation.commands import (
    HelpFormatter,
    cannot_write,
    number,
    output_file,
    output_video,
    writing_out,
)
from installation.commands.options import add_seed
from installation.commands.progress import StageProgress, load_with_progress
from installation.errors import UserError
from installation.files import read_bounded

if TYPE_CHECKING:  # the flow's modules load OpenCV: imported where used, not for --help
    from installation.flow.plan import PreparedFlow

MAX_FRAMES = 1_000_000
CHECK_SECONDS = 3.0  # of output the acceptance is measured on: 2 s of repeats and a margin
CHECK_FRAMES = 3    # fewer give no frame steps or flow to measure


def read_lines(path: str, size: tuple[int, int]):
    try:
        doc = json.loads(read_bounded(path))
    except FileNotFoundError:
        raise UserError(f"{path}: no such lines file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read the lines file ({exc})") from None
    except (json.JSONDecodeError, RecursionError) as exc:
        raise UserError(f"{path}: not valid JSON ({exc})") from None
    from installation.flow.lines import parse_lines
    return parse_lines(doc, size, where=path)


def read_mask(path: str, size: tuple[int, int]) -> np.ndarray:
    import cv2

    from installation.flow.plan import check_mask
    image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise UserError(f"{path}: not a readable mask image (a PNG, white where it flows)")
    return check_mask(image, size, where=path)


def sequence_document(prepared: PreparedFlow, restarts, fps: float, frames: int,
                      seed: int) -> dict:
    """What reproduces the output with the same clip: the phases' restarts and sources, the
    seed, the field (and the lines it came from or was traced to) and the flowing area."""
    plan = prepared.plan
    rows, cols = plan.field.shape[:2]
    flat = np.r_[False, plan.mask.ravel(), False].astype(np.int8)
    edges = np.flatnonzero(np.diff(flat))
    return {
        "fps": fps, "frames": frames, "size": list(plan.size), "method": "flow-maps",
        "seed": seed, "speed": plan.speed, "period": plan.period, "margin": plan.margin,
        "phases": [{"start": t, "phase": k, "source": s} for t, k, s in restarts],
        "lines": [line.to_json() for line in prepared.lines],
        "field": {"rows": rows, "cols": cols,
                  "vectors": np.round(plan.field, 3).reshape(-1).tolist()},
        "mask_runs": np.stack([edges[::2], edges[1::2] - edges[::2]], 1).reshape(-1).tolist(),
    }


def run_flow(args: argparse.Namespace) -> int:
    import render
    from installation.flow.plan import prepare
    from installation.flow.playback import FlowRegion, render_frames
    from installation.offline.synth import write_json

    clip = load_with_progress(args.clip)
    frames = clip.frames
    size = (frames.shape[2], frames.shape[1])
    lines = read_lines(args.lines, size) if args.lines else None
    mask = read_mask(args.mask, size) if args.mask else None
    period = int(round(args.period * clip.fps))
    prepared = prepare(frames, period, args.speed, mask, lines)
    plan = prepared.plan
    checked = []
    keep = int(round(CHECK_SECONDS * clip.fps))
    bar = StageProgress(f"flowing {args.frames} frames")
    try:
        with writing_out(args.out), ExitStack() as stack:
            context = stack.enter_context(render.create_context(headless=True, size=size))
            region = stack.enter_context(FlowRegion(context.ctx, frames, plan, args.seed,
                                                               clip.fps))
            output = stack.enter_context(render.VideoFileOutput(args.out, fps=clip.fps,
                                                                size=size)) if args.out else None
            for t, picture in enumerate(render_frames(region, args.frames)):
                if output is not None:
                    output.write(picture)
                if t < keep:
                    checked.append(picture)
                bar("rendering", t + 1, args.frames)
            restarts = [r for r in region.clock.restarts if r[0] < args.frames]
    finally:
        bar.close()
    if args.sequence_out:
        try:
            write_json(args.sequence_out, sequence_document(prepared, restarts, clip.fps,
                                                            args.frames, args.seed))
        except OSError as exc:
            raise cannot_write("--sequence-out", args.sequence_out, exc) from None
    if len(checked) >= CHECK_FRAMES:
        report_acceptance(frames, np.stack(checked), prepared, clip.fps)
    else:
        print(f"{len(checked)} frames: too few to measure the flow")
    return 0


def report_acceptance(clip: np.ndarray, output: np.ndarray, prepared: PreparedFlow,
                      fps: float) -> None:
    """Print the measured acceptance of the output's first seconds, one line per figure."""
    plan = prepared.plan
    from installation.flow.measure import acceptance
    report = acceptance(clip, output, plan.mask, plan.background, fps,
                        expected=prepared.target if prepared.edited else None)
    holds = report["holds"]
    speed, turn = report["speed"], report["direction_deg"]
    lines = [
        f"speed: {speed['output']:.3f} px/frame (asked {speed['input']:.3f})",
        f"direction: {turn['output']:.1f} deg (asked {turn['input']:.1f}, off by "
        f"{turn['difference']:.1f})",
        f"detail: {report['detail']['output']:.2f} (input {report['detail']['input']:.2f})",
        f"largest step: {report['step']['output_max']:.2f} (input median "
        f"{report['step']['input_median']:.2f})",
        f"least difference within {report['repeat']['window_frames']} frames: "
        f"{report['repeat']['least_difference']:.2f} (a repeat: under "
        f"{report['repeat']['limit']:.2f})",
        f"banks: largest change {report['banks']['largest_change']:.2f} grey levels",
    ]
    for line in lines:
        print(line)
    failed = [name for name, ok in holds.items() if not ok]
    if failed:
        print(f"warning: the output misses the acceptance on {', '.join(failed)}",
              file=sys.stderr)


def register(sub) -> None:
    p = sub.add_parser("flow", help="flow-based synthesis: a river or smoke that flows forever",
                       formatter_class=HelpFormatter)
    p.add_argument("clip", metavar="CLIP", help="a video of something that streams")
    p.add_argument("--frames", type=number(int, 1, MAX_FRAMES), required=True, metavar="N",
                   help="output frames")
    p.add_argument("--lines", metavar="LINES.json",
                   help='flow lines {"lines": [{"points": [[x, y], ...], "speed": PX}]} (speed '
                        "optional; default: found from the clip's optical flow)")
    p.add_argument("--mask", metavar="MASK.png",
                   help="where the picture flows (white), at the clip's size (default: found "
                        "from motion)")
    p.add_argument("--speed", type=number(float, 0, 100, above=True), default=1.0, metavar="X",
                   help="scale the flow's speed")
    p.add_argument("--period", type=number(float, 2, 600), default=2.0, metavar="SECONDS",
                   help="each phase's life: a new source frame of the clip starts flowing "
                        "every half period (the output never loops)")
    add_seed(p, "random seed of the source frames", metavar="S")
    p.add_argument("--out", type=output_video, metavar="VIDEO",
                   help="write the output (.avi, .mp4, .mkv)")
    p.add_argument("--sequence-out", type=output_file, metavar="SEQ.json",
                   help="write what reproduces the output: fps, frames, seed, period, the "
                        "phases' restarts and source frames, lines, field, flowing area")
    p.set_defaults(handler=run_flow)
