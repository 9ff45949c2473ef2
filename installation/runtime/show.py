"""A show: one clip playing as a texture, region by region, steered by the controller.

The gallery loop asks a show for one output frame at a time (:meth:`Show.layers`); the show
advances its players (the global one for the background or the whole picture, one per region)
and says what the renderer draws. Graphs can be replaced while it plays (a live clip's analysis
grows; loop mode toggles): a player reads its graph once per step, so a swap is atomic.

A region in flow mode keeps its texture track (it plays as that texture wherever its flow does
not run: the offline commands, a live clip, a flow that could not start), but while its flow
runs on the GL thread (:mod:`installation.runtime.parts.flow_layers`, which fills
:attr:`Show.flowing`) its layer shows the flow's picture instead.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import render
from installation.controllers import Steering
from installation.regions.textures import RegionTexture, region_masks, still_frame
from installation.runtime.layers import layer_for
from installation.texture.analysis import Analysis
from installation.texture.beat_play import BeatClock, BeatGate
from installation.texture.fades import jump_fades
from installation.texture.loops import best_loop, schedule
from installation.texture.player import LoopPlayer, RandomPlayer, SteeredPlayer, Step, Stepper
from installation.texture.steering import SteeringTables


@dataclass
class Track:
    """One region's player (inside a :class:`Stepper`) with its analysis and steering tables."""

    region: int
    stepper: Stepper
    analysis: Analysis
    tables: SteeringTables | None = None
    free: object | None = None  # the random/steered player kept while loop mode plays a loop

    @property
    def player(self):
        return self.stepper.player

    jump: tuple[int, int] | None = None  # (from, to) when the last step's player jumped

    def step(self) -> Step:
        step, self.jump = self.stepper.next()
        return step


def make_track(region: int, analysis: Analysis, seed: int, crossfade: int,
               tables: SteeringTables | None = None, start: int = 0) -> Track:
    player = (SteeredPlayer(tables, seed=seed, start=start) if tables is not None
              else RandomPlayer(analysis.graph, seed=seed, start=start,
                                min_cost=analysis.future.min_cost))
    return Track(region, Stepper(player, crossfade, analysis.n,
                                 fades=jump_fades(analysis.distance, crossfade)),
                 analysis, tables)


@dataclass
class Show:
    clip_id: str
    size: tuple[int, int]
    tracks: list[Track]
    masks: list[np.ndarray] | None = None  # renderer masks (background first) or None: one region
    transition: str = "crossfade"
    steer_region: int | None = None  # None: steering addresses every region
    background_still: int | None = None  # with regions: the still frame behind them
    shown: list[int] = field(default_factory=list)
    source: object | None = None  # what the show was built from (a live clip's texture)
    flow_plans: dict = field(default_factory=dict)  # region id -> FlowPlan: may play as a flow
    flowing: dict = field(default_factory=dict)  # region id -> frame key of its running flow
    steering: Steering | None = None  # the last steering given (the flows bend with it)

    @property
    def region_ids(self) -> list[int]:
        """The regions with their own track (0, the whole picture or background, excluded)."""
        return [t.region for t in self.tracks if t.region != 0]

    def steer(self, steering: Steering) -> None:
        self.steering = steering
        for t in self.tracks:
            if t.tables is None or not isinstance(t.player, SteeredPlayer):
                continue
            if self.steers(t.region):
                t.player.steer(steering.mode, steering.vector, steering.jump_rate)
            else:
                t.player.steer(steering.mode, None, 0.0)

    def set_loop_mode(self, on: bool) -> None:
        """Loop mode plays each region's best loop forever; off returns to random play."""
        for t in self.tracks:
            if on and t.free is None and t.analysis.loops:
                p = t.analysis.params
                frames = schedule(best_loop(t.analysis.loops, p.min_gap, p.max_loop_length))
                t.free, t.stepper.player = t.player, LoopPlayer(frames)
            elif not on and t.free is not None:
                t.stepper.player, t.free = t.free, None

    def follow_beats(self, clock: BeatClock) -> None:
        """Every region's random player jumps on the beats of ``clock`` from now on
        (``[texture] on_beat``; a loop plays on as it is)."""
        for t in self.tracks:
            core = random_core(t.free or t.player)
            if core is not None:
                core.beat = BeatGate(clock, t.analysis)

    def replace_graph(self, region: int, analysis: Analysis,
                      tables: SteeringTables | None = None) -> None:
        """A newer analysis of the same clip (more frames): the player keeps its place."""
        for t in self.tracks:
            if t.region == region:
                t.analysis, t.tables = analysis, tables or t.tables
                if isinstance(t.player, SteeredPlayer) and tables is not None:
                    t.player.set_tables(tables)
                elif isinstance(t.player, RandomPlayer):
                    t.player.graph = analysis.graph
                core = random_core(t.free or t.player)
                if core is not None and core.beat is not None:
                    core.beat.analysis = analysis
                # the fades measure the new analysis' distances: a jump into a frame the
                # old one did not have must not index past its matrix
                t.stepper.fader.n = analysis.n
                t.stepper.fader.fades = jump_fades(analysis.distance, t.stepper.fader.k)

    def steers(self, region: int) -> bool:
        """Whether the controller steers ``region``."""
        return self.steer_region is None or self.steer_region == region

    @property
    def jumps(self) -> list[tuple[int, int, int]]:
        """(region, from, to) of each region whose player jumped on the last step, as the
        player says (a new show starting elsewhere in the same clip is no jump)."""
        return [(t.region, *t.jump) for t in self.tracks if t.jump is not None]

    def steps(self) -> list[Step]:
        out = [t.step() for t in self.tracks]
        if self.background_still is not None:
            k = self.background_still
            out.insert(0, Step(k, k, 0.0))
        self.shown = [s.shown for s in out]
        return out

    def layers(self) -> list[render.RegionLayer]:
        """This output frame's layers, region 0 first. A morph's layers carry the pair where
        their jump's fade began (:func:`layer_for`): one optical flow per jump, per region. A
        region whose flow runs shows the flow's picture."""
        ids = ([0] if self.background_still is not None else []) + [t.region for t in self.tracks]
        return [render.RegionLayer(index, self.flowing[rid]) if rid in self.flowing
                else layer_for(s, self.transition, index, self.clip_id)
                for index, (rid, s) in enumerate(zip(ids, self.steps()))]


def random_core(player) -> RandomPlayer | None:
    """The Markov chain inside a random or steered player (None for a loop)."""
    return player.inner if isinstance(player, SteeredPlayer) else (
        player if isinstance(player, RandomPlayer) else None)


def build_show(clip_id: str, size: tuple[int, int], analysis: Analysis, *, seed: int = 0,
               crossfade: int = 3, transition: str = "crossfade",
               tables: SteeringTables | None = None,
               regions: list[RegionTexture] | None = None,
               region_tables: list[SteeringTables | None] | None = None,
               frames_for_still: np.ndarray | None = None,
               background: str = "still", steer_region: int | None = None) -> Show:
    """A show of one clip: the whole picture, or a background plus one track per region."""
    if not regions:
        return Show(clip_id, size, [make_track(0, analysis, seed, crossfade, tables)],
                    transition=transition, steer_region=steer_region)
    tracks = []
    still = None
    if background == "texture":
        tracks.append(make_track(0, analysis, seed, crossfade, tables))
    else:
        still = still_frame(frames_for_still) if frames_for_still is not None else 0
    region_tables = region_tables or [None] * len(regions)
    for rt, tab in zip(regions, region_tables):
        tracks.append(make_track(rt.region.id, rt.analysis, seed + rt.region.id, crossfade, tab))
    return Show(clip_id, size, tracks, masks=region_masks([r.region for r in regions], size),
                transition=transition, steer_region=steer_region, background_still=still)
