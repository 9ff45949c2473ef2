"""A sprite clip analysed for play: its repertoire's costs, velocities, reach and tables."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from installation.errors import UserError
from installation.sprites.clearance import FAR, NEAR, wall_needs
from installation.sprites.extract import SpriteClip
from installation.sprites.sprite_distance import (
    SpriteCosts,
    aligned_features,
    noise_distance,
    transition_costs,
)
from installation.sprites.tables import DEFAULT_DIRECTIONS, DIRECTION_WEIGHT, SpriteTables
from installation.texture.analysis import TextureParams
from installation.texture.probabilities import choose_sigma

Progress = Callable[[str, int, int], None]

TURN_SLACK = 2.0  # a jump may turn the sprite this many times the clip's own turn rate ...
MOVING = 0.3  # ... where both frames move faster than this share of the median speed
TURN_COST = 20.0  # mean costs more for a jump that turns the sprite further than that: what
# being 60 degrees off the stick costs over 10 frames, so the tables turn it through the frames
# where the subject turns and snap it round only where the clip has no such way (at 40 or 60,
# or priced by how far it turns, a fish wandering a small canvas came to a wall head on and
# stayed there, jumping every frame)
TURN_QUANTILE = 95  # the clip's turn rate: this percentile of its per-frame heading change


def moving_frames(velocity: np.ndarray, present: np.ndarray) -> np.ndarray:
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    median = float(np.median(speed[present])) if present.any() else 0.0
    return speed > MOVING * max(median, 1e-9)


def turn_steps(velocity: np.ndarray, present: np.ndarray, segments) -> np.ndarray:
    """Radians: the heading change between each two consecutive moving frames of a stretch."""
    moving = moving_frames(velocity, present)
    h = np.arctan2(velocity[:, 1], velocity[:, 0])
    turns = [np.zeros(0)]
    for a0, a1 in segments:
        i = np.arange(a0, a1 - 1)
        ok = moving[i] & moving[i + 1] & present[i] & present[i + 1]
        turns.append(np.abs(np.angle(np.exp(1j * (h[i + 1] - h[i]))))[ok])
    return np.concatenate(turns)


def clip_turn_rate(velocity: np.ndarray, present: np.ndarray, segments) -> float:
    """Radians per frame: how fast the filmed subject itself turns, the ``TURN_QUANTILE``
    percentile of the heading change between consecutive moving frames."""
    t = turn_steps(velocity, present, segments)
    return float(np.percentile(t, TURN_QUANTILE)) if t.size else float(np.pi)


def headings(velocity: np.ndarray, present: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(heading in radians, whether moving) per frame, for :func:`turns`."""
    return np.arctan2(velocity[:, 1], velocity[:, 0]), moving_frames(velocity, present)


def turns(heading: tuple[np.ndarray, np.ndarray], src, dst) -> np.ndarray:
    """How far (radians) a jump from frames ``src`` to ``dst`` (broadcast) turns the sprite at
    once; 0 where either frame is still (a still frame has no heading to keep); ``heading``
    is :func:`headings`'."""
    h, moving = heading
    turn = np.abs(np.angle(np.exp(1j * (h[dst] - h[src]))))
    return np.where(moving[dst] & moving[src], turn, 0.0)


def sharp_turns(heading: tuple[np.ndarray, np.ndarray], src, dst, limit: float) -> np.ndarray:
    """Whether a jump from ``src`` to ``dst`` turns the sprite more than ``limit`` at once."""
    return turns(heading, src, dst) > limit


def jump_ways(costs: SpriteCosts, velocity: np.ndarray, present: np.ndarray,
              limit: float) -> np.ndarray:
    """R x K bool over ``costs.dst``: what a wandering sprite may play next from each frame,
    its successor or a candidate shown whole that turns it no more than ``limit``."""
    turn = turns(headings(velocity, present), np.arange(costs.frames)[:, None], costs.dst)
    turn[:, 0] = 0.0  # the successor is the clip itself
    return np.isfinite(costs.cost_p) & present[costs.dst] & (turn <= limit + 1e-9)


def without_sharp_turns(costs: SpriteCosts, velocity: np.ndarray, present: np.ndarray,
                        limit: float, price: float = TURN_COST) -> SpriteCosts:
    """``costs`` with the jumps that turn the sprite more than ``limit`` radians at once
    (both frames moving) priced ``price`` mean costs more: a jump that turns it at once
    further than it turns by itself is a snap a visitor sees. The tables are solved with
    that price, so the sprite plans its turns through the frames where the subject turns,
    and snaps only where the clip has no such way (a turn it never makes)."""
    sharp = sharp_turns(headings(velocity, present), np.arange(costs.frames)[:, None],
                        costs.dst, limit)
    sharp[:, 0] = False  # the successor is the clip itself
    return replace(costs, cost_p=np.where(sharp, costs.cost_p + price * costs.unit,
                                          costs.cost_p))


@dataclass
class SpriteModel:
    clip: SpriteClip
    costs: SpriteCosts
    tables: SpriteTables
    velocity: np.ndarray  # R x 2
    extents: np.ndarray  # R x 4: (left, top, right, bottom) of each frame's picture
    present: np.ndarray  # R bool
    sigma: float  # temperature of the per-frame choice, P ~ exp(-excess / sigma)
    walls: tuple  # (near, far): the room each frame needs from each wall to play on, within
    # the turn rate, NEAR and FAR frames (installation.sprites.clearance)
    turn_rate: float = np.pi  # radians per frame the subject turns by itself (clip_turn_rate)
    turn_limit: float = np.inf  # radians: the most a jump may turn it (TURN_SLACK x turn_rate)

    @property
    def frames(self) -> int:
        return self.costs.frames

    @property
    def reach(self) -> np.ndarray:
        """The largest extent of any frame: (left, top, right, bottom)."""
        e = self.extents[self.present]
        return np.array([e[:, 0].min(), e[:, 1].min(), e[:, 2].max(), e[:, 3].max()])

    @property
    def radius(self) -> float:
        return float(np.abs(self.reach).max())

    def start_frame(self) -> int:
        """The frame with the cheapest free future: a good place to start playing."""
        m = np.where(self.present, self.tables.free.min_cost, np.inf)
        return int(np.argmin(m))


def analyze_sprite(clip: SpriteClip, params: TextureParams,
                   directions: int = DEFAULT_DIRECTIONS,
                   direction_weight: float = DIRECTION_WEIGHT,
                   progress: Progress | None = None,
                   turn_slack: float | None = TURN_SLACK) -> SpriteModel:
    """Distances, costs and the 2K + 2 tables of ``clip``'s repertoire; jumps turning the
    sprite more than ``turn_slack`` times the clip's turn rate are priced (None: not)."""
    report = progress or (lambda stage, done, total: None)
    total = 2 * directions + 4
    present = clip.repertoire_present()
    need = 2 * params.taps + params.min_gap + 2
    if int(clip.present.sum()) < need:
        raise UserError(f"the sprite is seen in {int(clip.present.sum())} frames; at least "
                        f"{need} are needed (a longer clip, or lower --min-gap / --taps)")
    report("features", 0, total)
    feats = aligned_features(clip, params.feature_width)
    report("distances", 1, total)
    costs = transition_costs(feats, clip.segments(), present, params.taps, params.min_gap,
                             params.p, noise=noise_distance(clip, feats))
    back = closest_return(clip, costs)
    if back is not None and back[2] > params.max_jump_factor * costs.step:
        # the texture core's bound on a usable jump: a return further than that is a visible
        # pop every time the sprite loops (a subject that turns or changes only one way)
        raise UserError(no_return(clip, costs, params.max_jump_factor))
    done = [2]

    def beat():
        done[0] += 1
        report("tables", done[0], total)

    velocity = clip.repertoire_velocity()
    rate = clip_turn_rate(velocity, present, clip.segments())
    if turn_slack is not None:
        costs = without_sharp_turns(costs, velocity, present, rate * turn_slack)
    tables = SpriteTables(costs, velocity, clip.segments(), params.alpha, directions,
                          direction_weight, beat=beat)
    if not np.isfinite(tables.free.min_cost[present]).any():
        raise UserError(no_return(clip, costs))
    sigma = params.sigma if params.sigma is not None else choose_sigma(
        costs.cost, params.sigma_multiple, params.p)
    extents = clip.extents()
    walls = tuple(wall_needs(costs.dst, jump_ways(costs, velocity, present, rate), velocity,
                             extents, present, (NEAR, FAR)))
    report("done", total, total)
    return SpriteModel(clip=clip, costs=costs, tables=tables, velocity=velocity,
                       extents=extents, present=present, sigma=sigma, walls=walls, turn_rate=rate,
                       turn_limit=np.inf if turn_slack is None else rate * turn_slack)


def closest_return(clip: SpriteClip, costs: SpriteCosts) -> tuple[int, int, float] | None:
    """(from, to, cost) of the cheapest jump back to an earlier frame of the same stretch,
    or None where there is none."""
    rows = np.arange(costs.frames)[:, None]
    back = np.zeros(costs.dst.shape, bool)
    for a0, a1 in clip.segments():
        inside = (rows >= a0) & (rows < a1)
        back |= inside & (costs.dst <= rows) & (costs.dst >= a0)
    c = np.where(back & np.isfinite(costs.cost), costs.cost, np.inf)
    if not np.isfinite(c).any():
        return None
    i, k = np.unravel_index(int(np.argmin(c)), c.shape)
    return int(i), int(costs.dst[i, k]), float(c[i, k])


def no_return(clip: SpriteClip, costs: SpriteCosts, max_steps: float | None = None) -> str:
    """The one line of a sprite that never comes back to a pose: its closest return in frame
    steps (against ``max_steps``, the most a usable jump may cost, where that is why) and
    against what the camera's noise alone makes of one pose."""
    head = "the sprite never comes back to a pose it had before, so it cannot play on"
    tail = "record a longer clip of the subject moving about"
    found = closest_return(clip, costs)
    if found is None:
        return f"{head}: no frame has a jump back to an earlier one; {tail}"
    i, j, best = found
    steps = best / costs.step if costs.step > 0 else float("inf")
    if costs.noise > 0:
        against = (f"{best / costs.noise:.1f} times what the camera's noise alone makes of one "
                   f"pose ({costs.noise:.3g}, noise {clip.noise:.1f} grey levels)")
    else:
        against = "the camera's noise could not be measured"
    seen = int(clip.present.sum())
    why = (f"a usable jump is at most {max_steps:g}" if max_steps is not None else
           f"every return leads into a frame it cannot leave ({seen} of {clip.n} frames seen "
           f"whole)")
    return (f"{head}: its closest return (frame {clip.source(i)[0]} to {clip.source(j)[0]}) "
            f"is {best:.3g}, {steps:.1f} frame steps and {against}; {why}; {tail}")
