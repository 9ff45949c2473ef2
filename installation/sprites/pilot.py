"""Per frame, the wanted vector of one sprite: the stick if it is pushed, else the target point
if there is one, else a wander; then pushed away from the other sprites and bent at the walls
(:mod:`installation.sprites.steer`).

A wander plans its turns: it looks ahead down its way as far as it swims while it turns a
quarter turn at the clip's median pace, and turns from a wall it sees there
(:func:`~installation.sprites.steer.clear_heading`). The player then holds its heading hard (no
jump turns it faster than the subject turns, :mod:`installation.sprites.sprite_player`) and
jumps early, or snaps once, where the repertoire's own ways on meet a wall
(:mod:`installation.sprites.clearance`): turned early, the clip's own turns take it round,
where a sprite that comes to a wall head on can only snap round or be pinned there."""
from __future__ import annotations

import math

import numpy as np

from installation.sprites.model import moving_frames, turn_steps
from installation.sprites.sprite_player import SpritePlayer
from installation.sprites.steer import (
    Wander,
    away_from_others,
    bend_at_walls,
    clear_heading,
    toward,
)

WALL_MARGIN = 0.6  # the walls bend the direction from this many sprite radii away
SLOW_RADIUS = 2.0  # a target slows the sprite from this many sprite radii away ...
SETTLE_RADIUS = 0.5  # ... and within this many it settles (asks for stillness) until it has
# drifted twice as far: aiming at a point it sits on would flip the direction every frame,
# and the sprite would jump every frame after it
LAG = 10  # frames a wanted turn takes to show in the sprite's heading (the tables' blend)
TURNING = 0.25  # a frame turning more than this share of the clip's turn rate is turning


class Pilot:
    def __init__(self, player: SpritePlayer, seed: int = 0, target=None,
                 follow_bend: bool = True, look_ahead: bool = True):
        self.player, self.follow_bend, self.look_ahead = player, follow_bend, look_ahead
        self.target = None if target is None else np.asarray(target, np.float64)
        self.wander = Wander(seed)
        radius = player.model.radius
        self.margin = max(WALL_MARGIN * radius, 8.0)
        self.slow_radius = SLOW_RADIUS * radius
        self.settle_radius = SETTLE_RADIUS * radius
        self.settled = False
        self.ahead = wall_lookahead(player)

    def want(self, stick: tuple[float, float] | None, others=None) -> np.ndarray:
        """The wanted vector for the next frame; ``stick`` is the controller's (x right,
        y down, length at most 1) or None at rest; ``others`` as for the player."""
        p = self.player
        pos = p.pos + p.velocity  # where the next frame is shown
        p.wandering = stick is None and self.target is None
        if stick is not None:
            want = np.array(stick, np.float64)
        elif self.target is not None:
            dist = float(np.hypot(*(self.target - pos)))
            limit = self.settle_radius * (2.0 if self.settled else 1.0)
            self.settled = dist < limit
            want = np.zeros(2) if self.settled else toward(pos, self.target, self.slow_radius)
        else:
            if self.look_ahead:
                v = p.velocity
                self.wander.heading = clear_heading(pos, self.wander.heading,
                                                    math.atan2(v[1], v[0]), p.model.reach,
                                                    p.size, self.ahead)
            want = self.wander()
        if others is not None and len(others[0]):
            want = want + away_from_others(pos, p.model.radius, *others)
        bent = bend_at_walls(want, pos, p.model.reach, p.size, self.margin, p.velocity)
        if (self.follow_bend and stick is None and self.target is None
                and np.hypot(*bent) > 1e-6):
            # the wander takes the bend as its own: it swims on along the wall or away, and
            # does not keep pushing into the wall (pinned there, every frame a jump)
            self.wander.heading = math.atan2(bent[1], bent[0])
        return bent


def wall_lookahead(player: SpritePlayer) -> float:
    """Pixels ahead a wandering sprite looks for walls: how far it swims at its median speed
    while it turns a quarter turn at the pace the subject turns when it turns (the median of
    the heading changes over a quarter of the turn rate: a creature swimming straight runs
    turns rarely, not slowly), plus ``LAG`` frames."""
    m = player.model
    moving = moving_frames(m.velocity, m.present) & m.present
    speed = float(np.median(np.hypot(*m.velocity[moving].T))) if moving.any() else 0.0
    steps = turn_steps(m.velocity, m.present, m.clip.segments())
    turning = steps[steps > TURNING * m.turn_rate]
    rate = max(float(np.median(turning)) if turning.size else m.turn_rate, 1e-3)
    return speed * (LAG + (math.pi / 2) / rate + straight_run(steps > TURNING * m.turn_rate))


def straight_run(turning: np.ndarray) -> float:
    """Frames: the median stretch between two turning frames. A wandering sprite's jumps turn
    it no faster than the subject turns, so it turns only where the clip turns, and it may
    have to play that far on before it comes to a turn (a creature swimming straight runs:
    a whole run; the fish, turning all the time: a few frames)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[1], turning.astype(int), [1]])))
    runs = np.diff(edges)[::2]
    runs = runs[runs > 0]
    return float(np.median(runs)) if runs.size else 0.0
