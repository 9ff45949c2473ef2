"""Steering tables: one future-cost solution per control setting, switched as the stick moves.

Range control: K target ranges of the clip's frames (even bins, or spans from the config, e.g.
its slow / variable / fast parts); the stick's x, in K equal zones from left to right, picks
one. Direction control: the cost of
landing on frame j grows with the angle between its velocity v_j and the wanted direction u
(a * C + b * angle(v_j, u)); tables exist for the 8 compass directions, and the stick picks the
nearest. No control (stick at rest) uses the unconstrained table. Every table is solved once,
up front, so a change of control switches tables at once. Inside the frames a table asks for
(a range, or the frames moving within 90 degrees of the direction), its play has the variety
of free play (:mod:`.steered_selection`), not the one cheapest loop there.
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable

import numpy as np

from installation.errors import UserError
from installation.texture.analysis import Analysis, control_sigma, with_penalty
from installation.texture.control import mean_cost, range_penalty
from installation.texture.probabilities import dense_options, dense_probabilities
from installation.texture.steered_selection import cannot_follow, free_visits, steered_graph

COMPASS = tuple((math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)) for k in range(8))
STILL_ANGLE = math.pi / 2  # a frame that does not move counts as neither with nor against u


def angle_to(velocity: np.ndarray, u: tuple[float, float], min_speed: float) -> np.ndarray:
    """Angle in [0, pi] between each v_j and u; STILL_ANGLE for frames slower than min_speed."""
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    cos = (velocity[:, 0] * u[0] + velocity[:, 1] * u[1]) / np.maximum(speed, 1e-9)
    ang = np.arccos(np.clip(cos, -1.0, 1.0))
    return np.where(speed >= min_speed, ang, STILL_ANGLE)


def moving_speed(velocity: np.ndarray) -> float:
    """The speed under which a frame counts as still: a quarter of the median moving speed."""
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    moving = speed[speed > 0]
    return 0.25 * float(np.median(moving)) if moving.size else np.inf


def direction_penalty(velocity: np.ndarray, u: tuple[float, float], weight: float,
                      unit: float) -> np.ndarray:
    """b * angle(v_j, u), with b = ``weight`` mean costs per radian-over-pi."""
    return weight * unit * angle_to(velocity, u, moving_speed(velocity)) / math.pi


def _joined(along: np.ndarray, chain: np.ndarray) -> np.ndarray:
    """The frames reached from an ``along`` frame, going forward, through ``chain`` frames
    only (the ``along`` frames themselves among them)."""
    index = np.arange(along.size)
    last = np.maximum.accumulate(np.where(chain, -1, index))  # the last frame not in a chain
    return (last >= 0) & along[np.maximum(last, 0)]


def moving_along(velocity: np.ndarray, u: tuple[float, float]) -> np.ndarray:
    """The frames a held stick asks for: moving within 90 degrees of ``u``; the still frames
    between two such frames (a motion that slows to turn and goes on the same way: on a disc
    shuttling left and right, the turning frames cut every right-moving run in two, and a held
    stick could not play through them); and the still frames that go on from such a frame,
    or lead into one, still moving within 45 degrees of ``u``, until one does not (a motion
    slowing down to reverse and speeding up from it: counted still, under a quarter of the
    median speed, the last and first frames of each run on two shuttles were neither way, 49
    of the 283 frames that truly move right)."""
    least = moving_speed(velocity)
    along = angle_to(velocity, u, least) < STILL_ANGLE
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    moving = np.flatnonzero(speed >= least)
    if moving.size == 0:
        return along
    index = np.arange(along.size)  # each still frame's nearest moving frames before and after
    before = np.searchsorted(moving, index, side="right") - 1
    after = np.searchsorted(moving, index, side="left")
    inner = (before >= 0) & (after < moving.size)
    prev = moving[np.clip(before, 0, moving.size - 1)]
    nxt = moving[np.clip(after, 0, moving.size - 1)]
    chain = (speed < least) & (angle_to(velocity, u, 0.0) < math.pi / 4)
    return (along | (inner & along[prev] & along[nxt]) | _joined(along, chain)
            | _joined(along[::-1], chain[::-1])[::-1])


def even_ranges(n: int, count: int) -> list[tuple[int, int]]:
    edges = np.linspace(0, n, count + 1).round().astype(int)
    return [(int(a), int(b) - 1) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def target_ranges(n: int, fps: float, count: int = 4,
                  spans: tuple[tuple[float, float], ...] = ()) -> list[tuple[int, int]]:
    """Range control's targets for a clip of n frames: ``spans`` (start, end) in seconds from
    the clip's start (e.g. the slow, variable and fast parts), clipped to the clip; spans that
    start after its end are dropped. Without spans, or with none left, ``count`` even parts."""
    frames = []
    for start, end in spans:
        a, b = int(round(start * fps)), min(int(round(end * fps)) - 1, n - 1)
        if a < n and b >= a:
            frames.append((a, b))
    return frames or even_ranges(n, count)


def nearest_compass(u: tuple[float, float]) -> int:
    return int(round(math.atan2(u[1], u[0]) / (math.pi / 4))) % 8


class SteeringTables:
    """The unconstrained analysis plus one analysis per range and per compass direction."""

    def __init__(self, base: Analysis, velocity: np.ndarray | None = None,
                 ranges: list[tuple[int, int]] | None = None, range_weight: float = 4.0,
                 direction_weight: float = 4.0, beat: Callable[[], None] = lambda: None):
        """``beat`` is called after each table (a supervised part's heartbeat: a clip's
        tables take a while on a slow machine)."""
        self.base = base
        unit = mean_cost(base.cost_p)
        self.ranges = ranges if ranges is not None else even_ranges(base.n, 4)
        for a, b in self.ranges:
            if not 0 <= a <= b < base.n:
                raise UserError(f"target range {a}:{b} lies outside frames 0:{base.n - 1}")
        sigma = control_sigma(base, beat)
        options = visits = None
        if base.selection is not None:  # free play's jump options and visits, for every table
            p = base.params
            options = dense_options(
                base.future_matrix(),
                np.power(base.distance, p.p, dtype=np.float64)
                + p.alpha * base.future.min_cost[None, :], base.cost)
            visits = free_visits(base)

        def table(penalty: np.ndarray, allowed: np.ndarray, follows: bool = True) -> Analysis:
            """The table asking for the ``allowed`` frames; free play where the clip cannot
            follow the stick there (variety first: the control table alone loops, on
            tree.avi held right in a 10-frame loop that followed 0.70 of steps)."""
            if options is not None and not follows:
                beat()
                return base
            analysis = with_penalty(base, penalty, sigma)
            if options is not None:
                graph = steered_graph(base, analysis, allowed, options, visits)
                analysis = replace(analysis, graph=graph, prob=dense_probabilities(graph))
            beat()
            return analysis

        frames = np.arange(base.n)
        self.by_range = [table(range_penalty(base.n, a, b, range_weight, unit),
                               (frames >= a) & (frames <= b))
                         for a, b in self.ranges]
        self.by_direction = []
        self.notes: list[str] = []  # one line naming the directions the clip cannot follow
        if velocity is not None:
            if len(velocity) != base.n:
                raise ValueError("one velocity per frame is needed")
            asked = [moving_along(velocity, u) for u in COMPASS]
            lost = [bool(a.any()) and cannot_follow(a, base.params.dwell) for a in asked]
            self.by_direction = [table(direction_penalty(velocity, u, direction_weight, unit),
                                       a, not out)
                                 for u, a, out in zip(COMPASS, asked, lost)]
            ways = [str(45 * k) for k, out in enumerate(lost) if out]
            if ways:
                self.notes = [f"this clip cannot follow a stick held at {', '.join(ways)} "
                              f"degrees: fewer than two of its runs of frames moving that way "
                              f"outlast the dwell ({base.params.dwell} frames); it plays "
                              f"freely then"]

    def select(self, mode: str, vector: tuple[float, float] | None) -> tuple[str, Analysis]:
        """(key, analysis) for a steering setting; the key changes exactly when the table does."""
        if vector is None:
            return "free", self.base
        if mode == "range":  # the stick's x in K equal zones, left to right: range k
            zones = len(self.ranges)
            k = min(int((vector[0] + 1.0) / 2.0 * zones), zones - 1)
            return f"range{k}", self.by_range[max(k, 0)]
        if mode == "direction":
            if not self.by_direction:
                raise ValueError("direction control needs frame velocities")
            k = nearest_compass(vector)
            return f"dir{k}", self.by_direction[k]
        raise UserError(f"unknown control mode {mode!r}; use direction or range")
