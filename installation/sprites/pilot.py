"""Per frame, the wanted vector of one sprite: the stick if it is pushed, else the target point
if there is one, else a wander; then pushed away from the other sprites and bent at the walls
(:mod:`installation.sprites.steer`)."""
from __future__ import annotations

import math

import numpy as np

from installation.sprites.sprite_player import SpritePlayer
from installation.sprites.steer import Wander, away_from_others, bend_at_walls, toward

WALL_MARGIN = 0.6  # the walls bend the direction from this many sprite radii away
SLOW_RADIUS = 2.0  # a target slows the sprite from this many sprite radii away ...
SETTLE_RADIUS = 0.5  # ... and within this many it settles (asks for stillness) until it has
# drifted twice as far: aiming at a point it sits on would flip the direction every frame,
# and the sprite would jump every frame after it


class Pilot:
    def __init__(self, player: SpritePlayer, seed: int = 0, target=None,
                 follow_bend: bool = True):
        self.player, self.follow_bend = player, follow_bend
        self.target = None if target is None else np.asarray(target, np.float64)
        self.wander = Wander(seed)
        radius = player.model.radius
        self.margin = max(WALL_MARGIN * radius, 8.0)
        self.slow_radius = SLOW_RADIUS * radius
        self.settle_radius = SETTLE_RADIUS * radius
        self.settled = False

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
