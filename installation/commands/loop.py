"""``loop``: a seamless video loop with a loop per pixel (Liao, Joshi and Hoppe 2013): each
pixel repeats its own period from its own start, so independent motions never jump."""
from __future__ import annotations

import argparse
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from installation.commands import HelpFormatter, number, output_file, output_video, writing_out
from installation.commands.progress import StageProgress, load_with_progress
from installation.errors import UserError

MIN_FRAMES = 4  # a loop of 2 frames starts after frame 0 and ends before the last


def period_map_plot(plan, frame: np.ndarray) -> np.ndarray:
    """The period map and the start map side by side over the clip's first frame, each label
    value in its own colour and named in a legend."""
    import cv2
    rows, cols = frame.shape[:2]
    scale = max(1, 360 // rows)
    panels = []
    for name, values in (("period", plan.labels.period), ("start", plan.labels.start)):
        full = values[plan.full((rows, cols))]
        kinds = sorted(set(full.ravel().tolist()))
        tint = frame.astype(np.float32) * 0.35
        legend = []
        for k, v in enumerate(kinds):
            colour = np.array(cv2.applyColorMap(np.uint8([[40 + 215 * k // max(1, len(kinds)
                                                                               - 1)]]),
                                                cv2.COLORMAP_TURBO)[0, 0], np.float32)
            if name == "period" and v == 1:
                colour = np.float32([90, 90, 90])
            tint[full == v] += 0.65 * colour
            label = ("still" if v == 1 else f"{v} frames") if name == "period" else f"frame {v}"
            legend.append((label, colour))
        panel = cv2.resize(tint.astype(np.uint8), (cols * scale, rows * scale),
                           interpolation=cv2.INTER_NEAREST)
        panel = np.vstack([np.full((28, panel.shape[1], 3), 255, np.uint8), panel,
                           np.full((18 * len(legend) + 8, panel.shape[1], 3), 255, np.uint8)])
        cv2.putText(panel, f"{name} of each pixel's loop", (6, 20), cv2.FONT_HERSHEY_SIMPLEX,
                    0.55, (0, 0, 0), 1, cv2.LINE_AA)
        for k, (label, colour) in enumerate(legend):
            y = 28 + rows * scale + 18 * k + 16
            cv2.rectangle(panel, (6, y - 11), (18, y), tuple(float(c) for c in colour), -1)
            cv2.putText(panel, label, (24, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1,
                        cv2.LINE_AA)
        panels.append(panel)
    height = max(p.shape[0] for p in panels)
    panels = [np.vstack([p, np.full((height - p.shape[0], p.shape[1], 3), 255, np.uint8)])
              for p in panels]
    return np.hstack([panels[0], np.full((height, 12, 3), 255, np.uint8), panels[1]])


def shader_frames(stack: ExitStack, frames: np.ndarray, plan, dynamism: float,
                  correction: np.ndarray | None):
    """The loop's ``plan.labels.length`` frames played by the renderer's shader on a headless
    context (``stack`` closes it), one output frame a draw, each pixel looping from its onset
    below ``dynamism`` (no fade: the command's slider is set once), the blend's
    ``correction`` added where one is given."""
    import render
    from installation.loops.play import shader_inputs
    from render.loop_playback import LoopPlayback

    labels, onset, first, last, still = shader_inputs(plan, frames.shape[1:3])
    context = stack.enter_context(render.create_context(headless=True, size=(64, 64)))
    blend = (correction, plan.looping, plan.factor) if correction is not None else None
    loop = stack.enter_context(LoopPlayback(context.ctx, labels, onset, plan.labels.length,
                                            first, last + 1 - first, blend=blend, still=still))
    loop.load(frames[first:last + 1])
    for t in range(plan.labels.length):
        loop.draw(t, dynamism)
        yield loop.read()


def run_loop(args: argparse.Namespace) -> int:
    from installation.commands.plot import check_image_path, write_image
    from installation.loops.play import StepMeter
    from installation.loops.solve import NothingMoves, solve_loop

    if args.plot:
        check_image_path(args.plot)
    clip = load_with_progress(args.clip)
    frames = clip.frames
    n = frames.shape[0]
    if n < MIN_FRAMES:  # no period of 2 fits (one frame had no frame steps to measure at all)
        raise UserError(f"the clip has {n} frame(s); a loop needs at least {MIN_FRAMES} (a "
                        "period of 2 frames and a frame on each side of it); give a longer clip")
    if args.period is not None and args.period > n - 2:
        raise UserError(f"--period {args.period}: longer than the clip allows ({n} frames: a "
                        f"period of at most {n - 2}); give a shorter period or a longer clip")
    try:
        plan = solve_loop(frames, args.period, args.dynamism)
    except NothingMoves as exc:
        if not args.out:
            raise UserError(f"{exc}; give --out VIDEO to have it written as VIDEO.still.png") \
                from None
        still = str(Path(args.out).with_suffix(".still.png"))
        write_image(still, exc.still)
        raise UserError(f"{exc}, written to {still}") from None
    length = plan.labels.length
    periods = plan.labels.period[plan.cells]
    used = sorted({int(p) for p in periods.ravel() if p > 1})
    print(f"candidate periods: {', '.join(map(str, plan.candidates))} frames")
    print(f"periods used: {', '.join(map(str, used)) or 'none (all still)'}; the loop: "
          f"{length} frames ({length / clip.fps:.1f} s), each period stretched to a whole "
          "number of loops in it")
    print(f"moving: {plan.moving_share():.0%} of the picture (dynamism {args.dynamism:g}); "
          f"consistency energy {plan.energy:.4f}")
    if args.plot:
        write_image(args.plot, period_map_plot(plan, frames[0]))
    correction = None
    if args.blend:
        from installation.loops.blend import loop_correction
        correction = loop_correction(frames, plan.labels, plan.looping)
        print(f"blend: the seams' correction reaches {np.abs(correction).max() * 255:.1f} grey "
              "levels")
    meter = StepMeter()
    bar = StageProgress(f"looping {length} frames")
    try:
        with writing_out(args.out), ExitStack() as stack:
            output = None
            if args.out:
                import render
                size = (frames.shape[2], frames.shape[1])
                output = stack.enter_context(render.VideoFileOutput(args.out, fps=clip.fps,
                                                                    size=size))
            for t, picture in enumerate(shader_frames(stack, frames, plan, args.dynamism,
                                                             correction)):
                meter(picture)
                if output is not None:
                    output.write(picture)
                bar("looping", t + 1, length)
    finally:
        bar.close()
    ratio = meter.wrap() / meter.median() if meter.median() > 0 else float("inf")
    # a motion that speeds up and slows down (a pendulum) has steps well over the median where
    # it is fastest: the largest step inside the loop says whether the wrap is a seam or not
    print(f"wrap step: {meter.wrap():.2f} grey levels, {ratio:.2f}x the median step "
          f"{meter.median():.2f} (the largest inside the loop: {meter.largest():.2f})")
    return 0


def register(sub) -> None:
    p = sub.add_parser("loop", help="a seamless loop with its own period and start per pixel "
                                    "(Liao et al. 2013): independent motions never jump",
                       formatter_class=HelpFormatter)
    p.add_argument("clip", metavar="CLIP", help="a video in which things move and repeat")
    p.add_argument("--period", type=number(int, 2, 100_000), metavar="FRAMES",
                   help="every moving pixel's period, the loop's length (default: each pixel "
                        "picks among the clip's dominant periods)")
    p.add_argument("--dynamism", type=number(float, 0, 1), default=1.0, metavar="0..1",
                   help="how much of the picture moves: 0 a still frame, 1 every pixel worth "
                        "looping")
    p.add_argument("--no-blend", dest="blend", action="store_false",
                   help="leave the seams as the cut made them (default: the screened Poisson "
                        "blend in space and time)")
    p.add_argument("--out", type=output_video, metavar="VIDEO",
                   help="write one pass of the loop (.avi, .mp4, .mkv); played over and over "
                        "it never jumps")
    p.add_argument("--plot", type=output_file, metavar="PNG",
                   help="write the period and start maps")
    p.set_defaults(handler=run_loop)
