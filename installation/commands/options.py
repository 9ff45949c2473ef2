"""The options that several commands take, each declared here once: its name, metavar, type and
default, so that ``--controller`` or ``--monitor`` reads the same value the same way in every
command. What an option does differs by command, so each command words its help (the shared
phrases are here too, so that the spelling of a spec is written once).

The method's parameters (``--feature-width`` ... ``--target-weight``), which every command that
analyses a clip takes, are one group: :func:`add_texture_options`, read back by
:func:`params_from`.
"""
from __future__ import annotations

import argparse
from dataclasses import replace

from installation.commands import (
    monitor_choice,
    number,
    output_file,
    positive_seconds,
    rng_seed,
    setting,
)
from installation.texture.analysis import TextureParams

DEFAULTS = TextureParams()
CONTROLLER_SPECS = "auto, hidraw:/dev/hidrawN or replay:FILE.jsonl"
ANY_CONTROLLER = "auto, none, hidraw:/dev/hidrawN or replay:FILE.jsonl"  # none: no controller
OFFLINE_CLOCK = "(output frame t reads the controller at t / fps)"
STORE_HELP = "clip library folder (default: $VT_STORE or ~/.local/share/video-texture/clips)"


def add_controller(p: argparse.ArgumentParser, help: str, *, default: str | None = None) -> None:
    """``--controller SPEC``: a controller spec (parsed by ``parse_controller_spec`` where it is
    used, so the config's ``controller.device`` and the option read the same)."""
    p.add_argument("--controller", default=default, metavar="SPEC", help=help)


def frame_steering(spec: str, fps: float, *, threaded: bool | None = False):
    """(controller, steering(t)): the controller's steering as output frame ``t`` reads it,
    :data:`OFFLINE_CLOCK`, so that a run written to a file is the same however fast it renders
    (the frame count is the clock, live too); ``threaded`` as ``open_controller`` takes it."""
    from installation.controllers import SteeringMapper, open_controller
    now = [0.0]
    controller = open_controller(spec, clock=lambda: now[0], threaded=threaded)
    mapper = SteeringMapper()

    def steering(t: int):
        now[0] = t / fps
        return mapper.update(controller.poll())
    return controller, steering


def add_record(p: argparse.ArgumentParser, what: str) -> None:
    """``--record FILE`` and ``--seconds``: a device's ``what`` recorded to a JSON Lines file
    for a replay (``controllers``, ``midi``), for ten seconds unless told."""
    p.add_argument("--record", type=output_file, metavar="FILE",
                   help=f"record the {what} to FILE")
    p.add_argument("--seconds", type=positive_seconds, default=10.0, help="how long to record")


def add_window(p: argparse.ArgumentParser, *, monitor: str, fullscreen: str | None = None) -> None:
    """``--fullscreen`` and ``--monitor INDEX|NAME``, the two options of a command that shows a
    window."""
    p.add_argument("--fullscreen", action="store_true", help=fullscreen)
    p.add_argument("--monitor", default=None, type=monitor_choice, help=monitor)


def add_seed(p: argparse.ArgumentParser, help: str | None = None, *,
             metavar: str | None = None) -> None:
    """``--seed``: the seed of a command's random generator (0 .. 2^32 - 1, default 0)."""
    p.add_argument("--seed", type=rng_seed, default=0, metavar=metavar, help=help)


def add_store(p: argparse.ArgumentParser) -> None:
    """``--store DIR``: the clip library (default: ``$VT_STORE``, else the user's data folder)."""
    p.add_argument("--store", default=None, help=STORE_HELP)


def add_texture_options(p: argparse.ArgumentParser, *, target: bool = True) -> None:
    """The method's parameters, shared by every command that analyses a clip; ``target=False``
    leaves out --target, for a command whose controller steers instead (play)."""
    g = p.add_argument_group("video-texture parameters")
    g.add_argument("--feature-width", type=setting("feature_width"),
                   default=DEFAULTS.feature_width,
                   help="frames are shrunk by a whole factor to about this width for matching")
    g.add_argument("--taps", type=setting("taps"), default=DEFAULTS.taps,
                   help="half-width m of the dynamics-preserving filter (0 turns it off)")
    g.add_argument("--p", type=setting("p"), default=DEFAULTS.p,
                   help="exponent on transition costs")
    g.add_argument("--alpha", type=setting("alpha"),
                   default=DEFAULTS.alpha,
                   help="discount of the future cost, in (0, 1)")
    g.add_argument("--jump-rate", type=setting("jump_rate"), default=DEFAULTS.jump_rate,
                   metavar="R",
                   help="mean jumps per second of random play, where the clip's good jumps "
                        "allow it: the jump selection is fitted to it per clip and region, "
                        "the control tables' sigma too (0: the paper's rule, sigma from "
                        "--sigma-multiple)")
    g.add_argument("--sigma", type=setting("sigma"), default=None,
                   help="temperature of the paper's jump probabilities P ~ exp(-F/sigma), for "
                        "free play too (default: the jump selection; control tables fit sigma "
                        "to --jump-rate)")
    g.add_argument("--sigma-multiple", type=setting("sigma_multiple"),
                   default=DEFAULTS.sigma_multiple,
                   help="with --jump-rate 0: sigma as a multiple of the mean finite non-zero "
                        "cost")
    g.add_argument("--prune", type=setting("prune_threshold"), dest="prune_threshold",
                   metavar="PRUNE", default=DEFAULTS.prune_threshold,
                   help="drop transitions less likely than this")
    g.add_argument("--min-gap", type=setting("min_gap"), default=DEFAULTS.min_gap,
                   help="forbid jumps landing within this many frames of the next frame "
                        "(no frozen frames, no tiny loops)")
    g.add_argument("--variety", type=setting("variety"), default=DEFAULTS.variety,
                   metavar="SHARE",
                   help="the share of the paper's variety (coverage, evenness at the same rate) "
                        "free play keeps: lower for less visible jumps, higher for more variety")
    g.add_argument("--min-dwell", type=setting("min_dwell"), default=DEFAULTS.min_dwell,
                   metavar="SECONDS",
                   help="plain play after each jump before the next may come (at least the "
                        "crossfade + 2 frames): no bursts of jumps, no double exposures")
    if not target:
        return
    g.add_argument("--target", metavar="A:B", default=None,
                   help="steer playback into frames A..B and keep it there")
    g.add_argument("--target-weight", type=number(float, 0, 1e6, above=True), default=4.0,
                   help="strength of the --target term, in mean transition costs")


def params_from(args: argparse.Namespace) -> TextureParams:
    """The method's parameters of a command line; with its --crossfade, where it has one."""
    params = DEFAULTS.with_settings(vars(args))
    crossfade = getattr(args, "crossfade", None)
    return params if crossfade is None else replace(params, crossfade=crossfade)
