"""A sprite clip analysed for play: its repertoire's costs, velocities, reach and tables."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from installation.errors import UserError
from installation.sprites.extract import SpriteClip
from installation.sprites.sprite_distance import SpriteCosts, aligned_features, transition_costs
from installation.sprites.tables import DEFAULT_DIRECTIONS, DIRECTION_WEIGHT, SpriteTables
from installation.texture.analysis import TextureParams
from installation.texture.probabilities import choose_sigma

Progress = Callable[[str, int, int], None]


@dataclass
class SpriteModel:
    clip: SpriteClip
    costs: SpriteCosts
    tables: SpriteTables
    velocity: np.ndarray  # R x 2
    extents: np.ndarray  # R x 4: (left, top, right, bottom) of each frame's picture
    present: np.ndarray  # R bool
    sigma: float  # temperature of the per-frame choice, P ~ exp(-excess / sigma)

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
                   progress: Progress | None = None) -> SpriteModel:
    """Distances, costs and the 2K + 2 tables of ``clip``'s repertoire."""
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
                             params.p)
    done = [2]

    def beat():
        done[0] += 1
        report("tables", done[0], total)

    velocity = clip.repertoire_velocity()
    tables = SpriteTables(costs, velocity, clip.segments(), params.alpha, directions,
                          direction_weight, beat=beat)
    if not np.isfinite(tables.free.min_cost[present]).any():
        raise UserError("the sprite never comes back to a pose it had before, so it cannot "
                        "play on; record a longer clip of the subject moving about")
    sigma = params.sigma if params.sigma is not None else choose_sigma(
        costs.cost, params.sigma_multiple, params.p)
    report("done", total, total)
    return SpriteModel(clip=clip, costs=costs, tables=tables, velocity=velocity,
                       extents=clip.extents(), present=present, sigma=sigma)
