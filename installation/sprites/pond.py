"""A pond: up to K sprites on one canvas, each with its own player; the controller steers the
newest, the others wander, and all keep clear of each other and of the walls.

What a host (the gallery, ``installation sprite``) calls, once per output frame::

    pond = Pond((1920, 1080), capacity=6, seed=0)
    pond.add(model)                     # a SpriteModel (analyze_sprite); the oldest leaves
    steps = pond.step(steering.vector)  # the stick (x right, y down) or None at rest
    pond.draw(renderer)                 # a render.sprites.SpriteRenderer over the background

:meth:`draw` is the one place here that meets GL, through the renderer passed in: it uploads
each sprite's crops once and releases them when the sprite leaves.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from itertools import count

import numpy as np

from installation.errors import UserError
from installation.sprites.model import SpriteModel
from installation.sprites.pilot import Pilot
from installation.sprites.sprite_player import SpritePlayer, SpriteStep


@dataclass
class PondSprite:
    id: int
    model: SpriteModel
    player: SpritePlayer
    pilot: Pilot
    sheet: int | None = None  # the renderer's sheet, once drawn
    step: SpriteStep | None = field(default=None)


class Pond:
    def __init__(self, size: tuple[int, int], capacity: int = 6, seed: int = 0,
                 crossfade: int = 3):
        if capacity < 1:
            raise UserError(f"a pond holds at least one sprite, not {capacity}")
        self.size, self.capacity, self.seed, self.crossfade = size, capacity, seed, crossfade
        self.sprites: list[PondSprite] = []  # oldest first
        self._ids = count()
        self._released: list[int] = []  # sheets of sprites that left, to release on draw
        self._renderer = None

    def add(self, model: SpriteModel, start=None) -> int:
        """A new sprite (it becomes the steered one); the oldest leaves when the pond is full.
        It starts at ``start`` or at the free place farthest from the others."""
        sid = next(self._ids)
        if start is None:
            start = self._free_place(model)
        player = SpritePlayer(model, self.size, start=start, seed=self.seed + sid,
                              crossfade=self.crossfade)
        self.sprites.append(PondSprite(sid, model, player, Pilot(player, seed=self.seed + sid)))
        while len(self.sprites) > self.capacity:
            self.remove(self.sprites[0].id)
        return sid

    def remove(self, sid: int) -> None:
        for s in self.sprites:
            if s.id == sid:
                self.sprites.remove(s)
                if s.sheet is not None:
                    self._released.append(s.sheet)
                return
        raise KeyError(f"no sprite {sid} in the pond")

    def _free_place(self, model: SpriteModel) -> np.ndarray:
        """Of a coarse grid of places the sprite fits at, the one farthest from the others."""
        w, h = self.size
        r = model.reach
        xs = np.linspace(-r[0], w - r[2], 7) if w - r[2] > -r[0] else np.array([w / 2])
        ys = np.linspace(-r[1], h - r[3], 5) if h - r[3] > -r[1] else np.array([h / 2])
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        if not self.sprites:
            return np.array([w / 2, h / 2])
        others = np.array([s.player.pos for s in self.sprites])
        gap = np.min(np.linalg.norm(grid[:, None] - others[None], axis=2), axis=1)
        return grid[int(np.argmax(gap))]

    def step(self, stick: tuple[float, float] | None) -> list[SpriteStep]:
        """One output frame for every sprite, oldest first: the newest follows ``stick``
        (wanders when it is None), the others wander."""
        centres = np.array([s.player.pos for s in self.sprites])
        radii = np.array([s.model.radius for s in self.sprites])
        out = []
        for k, s in enumerate(self.sprites):
            rest = np.arange(len(self.sprites)) != k
            others = (centres[rest], radii[rest])
            steer = stick if k == len(self.sprites) - 1 else None
            s.step = s.player.advance(s.pilot.want(steer, others), others)
            out.append(s.step)
        return out

    def draw(self, renderer) -> None:
        """Draw the pond's current frame with ``renderer`` (a render.sprites.SpriteRenderer,
        the same one every frame)."""
        from render.sprites import SpriteDraw
        if renderer is not self._renderer:  # a new renderer holds none of our sheets
            self._renderer, self._released = renderer, []
            for s in self.sprites:
                s.sheet = None
        for sheet in self._released:
            renderer.remove_sheet(sheet)
        self._released = []
        draws = []
        for s in self.sprites:
            if s.sheet is None:
                s.sheet = renderer.add_sheet(s.model.clip.crops)
            draws.append(sprite_draw(SpriteDraw, s.sheet, s.model, s.step or s.player.current()))
        renderer.draw(draws)


def sprite_draw(kind, sheet: int, model: SpriteModel, step: SpriteStep):
    """The renderer's draw record (``kind``: render.sprites.SpriteDraw) for one step."""
    clip = model.clip
    pos = np.array(step.pos)

    def place(r: int):
        i, flip = clip.source(r)
        origin = pos - clip.anchor(r)
        return i, (float(origin[0]), float(origin[1])), flip

    a, a_origin, a_flip = place(step.a)
    if step.weight <= 0.0 or step.b == step.a:
        return kind(sheet, a, a_origin, a_flip)
    b, b_origin, b_flip = place(step.b)
    return kind(sheet, a, a_origin, a_flip, b, b_origin, b_flip, float(step.weight))
