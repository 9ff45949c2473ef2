"""``run`` (the installation) and ``play`` (one clip, live); ``demo`` runs the former too."""
from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from dataclasses import replace

from installation.commands import HelpFormatter, positive_seconds
from installation.commands.options import (
    ANY_CONTROLLER,
    DEFAULTS,
    add_controller,
    add_seed,
    add_texture_options,
    add_window,
    params_from,
)
from installation.errors import UserError
from installation.texture.analysis import TextureParams


def run_gallery(config, seconds: float | None, on_frame=None, opening=None) -> int:
    """``on_frame(gallery)`` is called after every drawn frame (the demo counts what showed);
    ``opening``: a clip file that plays while no library clip is ready (the demo's)."""
    from installation.runtime.gallery import Gallery
    from installation.runtime.ops.checks import check_devices
    from installation.runtime.ops.logs import setup_logging, shutdown_logging
    from installation.runtime.remote.board import StatusBoard
    from installation.runtime.remote.web_server import CLOSE_SECONDS, StatusServer

    if config.sync.role == "follower":  # no camera, controller or analysis of its own
        return run_follower_gallery(config, seconds)
    problems = check_devices(config)
    # A camera or controller that is missing at start is no reason to leave the screen dark:
    # say so, play the library, and let the camera part keep trying. Anything else is fatal.
    absent = [p for p in problems if not p.fatal]
    fatal = [p for p in problems if p.fatal]
    if fatal:  # every problem at once, the ones it could have started without included
        raise UserError("\n".join([str(p) for p in fatal] + [
            f"{p} (alone, only a warning: it would start without it)" for p in absent]))
    handlers = setup_logging(config.logging, console=True)
    for problem in absent:
        logging.getLogger("installation").warning("%s (starting without it)", problem)
    board = StatusBoard()
    server = StatusServer(board, config.status.listen, config.status.token)
    gallery = None
    try:
        print(f"page: {server.url}/  status: {server.url}/status", file=sys.stderr)
        gallery = Gallery(config, seconds=seconds, board=board, on_frame=on_frame,
                          opening=opening)
        return gallery.run()
    finally:  # the server's close gets what is left of the gallery's shutdown deadline
        server.close(CLOSE_SECONDS if gallery is None else gallery.shutdown.left())
        shutdown_logging(handlers)


def run_follower_gallery(config, seconds: float | None) -> int:
    """``[sync] role = "follower"``: the leader's frames in this viewport, with the log and the
    status page as a gallery has them."""
    from installation.runtime.ops.logs import setup_logging, shutdown_logging
    from installation.runtime.remote.board import StatusBoard
    from installation.runtime.remote.sync_follower import run_follower
    from installation.runtime.remote.web_server import StatusServer

    handlers = setup_logging(config.logging, console=True)
    board = StatusBoard()
    server = StatusServer(board, config.status.listen, config.status.token)
    try:
        print(f"page: {server.url}/  status: {server.url}/status", file=sys.stderr)
        return run_follower(config, seconds, board)
    finally:
        server.close()
        shutdown_logging(handlers)


def cmd_run(args: argparse.Namespace) -> int:
    from installation.runtime.config import load_config
    config = load_config(args.config)
    if args.controller is not None:  # e.g. replay:FILE to rehearse a visitor without a device
        config = config.model_copy(update={"controller": config.controller.model_copy(
            update={"device": args.controller})})
    return run_gallery(config, args.seconds)


def cmd_play(args: argparse.Namespace) -> int:
    import render
    from capture.clip_file import open_clip
    from installation.controllers import SteeringMapper, open_controller
    from installation.runtime.parts.prepare import TextureSettings, prepare_clip

    if args.monitor is not None and not args.fullscreen:  # a window goes where the desktop puts it
        raise UserError(f"--monitor {args.monitor}: picks the monitor for --fullscreen; add "
                        "--fullscreen, or leave --monitor out for a window")
    if not os.environ.get("DISPLAY"):
        raise UserError("no display: play needs a screen (DISPLAY is unset); render to a file "
                        "with 'installation synth CLIP --frames N --out VIDEO' instead")
    with open_clip(args.clip) as reader:  # missing, a folder, not a video: said as analyze says
        size = (reader.header.width, reader.header.height)
    settings, mapping = TextureSettings(), None
    if args.config:  # the gallery's texture settings, controller mapping and range targets
        from installation.runtime.assemble import texture_settings
        from installation.runtime.config import load_config
        gallery = load_config(args.config)
        settings, mapping = texture_settings(gallery), gallery.controller.mapping
    settings = replace(settings, params=method_params(args, settings.params))
    clip = prepare_clip(args.clip, "clip", size, settings)
    show = clip.show(settings, seed=args.seed)
    with render.create_context(headless=False, fullscreen=args.fullscreen, monitor=args.monitor,
                               size=size) as context, \
            render.Renderer(context, source_size=size, frame_provider=lambda c, i:
                            clip.store.get(i)) as renderer, \
            open_controller(args.controller, mapping=mapping) as controller:
        mapper = SteeringMapper(mapping, mode=args.control)
        if show.masks:
            renderer.set_regions(show.masks, feather_px=settings.feather)
        out = render.WindowOutput(context, clip.fps)
        end = time.monotonic() + args.seconds if args.seconds else None
        while not out.should_close and (end is None or time.monotonic() < end):
            show.steer(mapper.update(controller.poll()))
            renderer.draw(show.layers())
            out.write(renderer)
        print(f"played {args.clip}: {out.dropped} frames dropped", file=sys.stderr)
    clip.store.close()
    return 0


def method_params(args: argparse.Namespace, base: TextureParams) -> TextureParams:
    """The method's parameters for play: ``base`` (the config's, or the defaults) with every
    option given a value other than its default on the command line in its place."""
    return base.with_settings({name: value for name, value in vars(params_from(args)).items()
                               if value != getattr(DEFAULTS, name)})


def register(sub) -> None:
    fmt = HelpFormatter
    p = sub.add_parser("run", help="run the installation from a gallery config",
                       formatter_class=fmt)
    p.add_argument("--config", required=True, metavar="gallery.toml")
    p.add_argument("--seconds", type=positive_seconds, default=None, help="stop after this long")
    add_controller(p, f"override controller.device: {ANY_CONTROLLER}")
    p.set_defaults(handler=cmd_run)

    p = sub.add_parser("play", help="play one clip live as a texture in a window",
                       formatter_class=fmt)
    p.add_argument("clip", help="video file")
    add_window(p, monitor="monitor index (0, 1, ...) or name (or part of it)")
    p.add_argument("--seconds", type=positive_seconds, default=None, help="stop after this long")
    add_seed(p)
    add_controller(p, ANY_CONTROLLER, default="auto")
    p.add_argument("--control", choices=("direction", "range"), default=None,
                   help="what the stick steers (default: the --config mapping's mode, else "
                        "direction)")
    p.add_argument("--config", metavar="GALLERY.toml", default=None,
                   help="play with a gallery config's [texture] settings and [controller] "
                        "mapping and ranges (a method option set here to other than its default "
                        "overrides the config's)")
    add_texture_options(p, target=False)
    p.set_defaults(handler=cmd_play)
