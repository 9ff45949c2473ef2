"""Path fitting and steering on the motion graph: both search walks that follow a ground path.

Path fitting minimises, over output frames, the squared ground distance between the root and
the path point at the root's progress, plus the squared lag of that progress behind the
capture's median pace. Progress advances by each root step's component along the path's
direction there (never backwards): a root that cuts a corner, or swings wide at a U-turn, is
matched to the path beside it, not to a point further on. (Matching the root's own arc length
instead, as before, let every metre of wandering count as progress, so the fit fell behind the
path it claimed to have followed and stopped short: 18% of the length on a doubled-back path.)
The lag term is what rewards progress: without it, turning on the spot beside the path is
cheap. Branch and bound searches the walks of the next ``horizon`` frames, commits the first
``commit`` frames of the best (a path fit: at most a sixth of the horizon), and searches
again; the rest of that best walk is the next search's first bound. The fit ends on the frame
whose progress reaches the path's end.
Steering (:class:`StickDriver`) fits, before each commit, a straight path the way the stick
points. Both play their moves through :meth:`~installation.motion.synthesis.Walker.play`.

A path may name a style per stretch (Kovar et al.'s multi-style fit: walk, then run, then
walk). Each output frame whose source frame has another style than the path asks for at the
root's progress then costs as much as a frame ``STYLE_SECONDS`` of travel off the path, and the
lag is measured against the pace of the style asked for (each style's own median step), so a
walk stretch is not hurried by a run's pace, nor a run stretch slowed to a walk's.
"""
from __future__ import annotations

import bisect
import math
import time
from typing import Callable

import numpy as np

from installation.motion.synthesis import Walker
from installation.texture.markov import sample_next

LAG_WEIGHT = 0.1  # of the squared lag behind the capture's pace, beside the squared distance
# partial walks expanded per path-fit search: with it the walker fixture's 2,400 cm arc, S and
# zig-zag are followed within 1.4% RMS, in 4-10 s each on a loaded core (steering keeps 60,000)
SEARCH_BUDGET = 5_000
# a path fit commits at most 1/FIT_COMMIT_PARTS of its horizon, so each frame it commits was
# chosen seeing at least the rest of the horizon ahead: committing a quarter (15 frames of 60,
# 45 ahead) the walker fixture's walk came onto a 90-degree corner where the path asks for the
# run next, looped there and left it on the walk (0.80 of that run stretch from the run); a
# sixth (50 ahead) takes >= 0.97 of every stretch on the zig-zags, S and arc, at ~1.2x the CPU
FIT_COMMIT_PARTS = 6
# a frame of the wrong style costs as much as a frame this many seconds of travel (at the
# capture's median pace) off the path: a switch of style is worth a detour, not losing the path
STYLE_SECONDS = 1.0


class Path:
    """A polyline on the ground, parametrised by arc length. ``by_arc``: the root's own arc
    length is its progress (steering's straight paths, which it tracked best that way: the
    live stick test turned less with progress along the line). ``styles``: (from point,
    label) pairs, point indices ascending: the style asked for from that point on, up to the
    next pair's point (before the first pair's point, any style)."""

    def __init__(self, points, by_arc: bool = False, styles=()):
        self.by_arc = by_arc
        self.points = np.asarray(points, np.float64)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self.cum[-1])
        froms = [int(k) for k, _ in styles]
        if any(not 0 <= k < len(self.points) - 1 for k in froms) or froms != sorted(set(froms)):
            raise ValueError("style points must be ascending indices of the path's points, "
                             "each a segment's start")
        self.styles = [(float(self.cum[k]), str(label)) for k, label in styles]
        self._end = self.end_direction()
        self._cum, self._xz = self.cum.tolist(), self.points.tolist()
        seg_dir = np.diff(self.points, axis=0) / np.maximum(seg, 1e-12)[:, None]
        self._dir = [tuple(d) if n > 0 else tuple(self._end) for d, n in zip(seg_dir, seg)]

    def follow(self, s: float, lx: float, lz: float, x: float, z: float):
        """Progress after a root step from (lx, lz) to (x, z) at progress ``s``: the step's
        component along the path's direction at ``s``, never backwards; with the path point
        there. Plain floats (the search's inner loop)."""
        if self.by_arc:
            s += math.hypot(x - lx, z - lz)
            return (s,) + self.point(s)
        if s >= self.length:
            dx, dz = self._end
        else:
            dx, dz = self._dir[max(0, bisect.bisect_right(self._cum, s) - 1)]
        s += max(0.0, (x - lx) * dx + (z - lz) * dz)
        return (s,) + self.point(s)

    def style(self, s: float) -> str | None:
        """The style asked for at progress ``s`` (None: any)."""
        k = bisect.bisect_right([b for b, _ in self.styles], s) - 1
        return self.styles[k][1] if k >= 0 else None

    def errors(self, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per frame of a root track (n, 2): its progress and its distance to the path point
        there (the first frame at progress 0)."""
        s, out = 0.0, [(0.0, float(np.hypot(*(root[0] - self.points[0]))))]
        for (lx, lz), (x, z) in zip(root[:-1].tolist(), root[1:].tolist()):
            s, px, pz = self.follow(s, lx, lz, x, z)
            out.append((s, math.hypot(x - px, z - pz)))
        return tuple(np.array(c) for c in zip(*out))

    def point(self, s: float) -> tuple[float, float]:
        """The point at arc length ``s``, in plain floats (the search's inner loop); past the
        end, the last segment goes on straight (a search that looks beyond the end scores
        walking on, not turning back to the end)."""
        if s >= self.length:
            x, z = self._xz[-1]
            return x + (s - self.length) * self._end[0], z + (s - self.length) * self._end[1]
        if s <= 0.0:
            return tuple(self._xz[0])
        k = bisect.bisect_right(self._cum, s) - 1
        span = self._cum[k + 1] - self._cum[k]
        f = (s - self._cum[k]) / span if span > 0 else 0.0
        (x0, z0), (x1, z1) = self._xz[k], self._xz[k + 1]
        return x0 + f * (x1 - x0), z0 + f * (z1 - z0)

    def direction(self) -> np.ndarray:
        """The unit direction of the first segment of non-zero length."""
        seg = np.diff(self.points, axis=0)
        norm = np.linalg.norm(seg, axis=1)
        first = int(np.argmax(norm > 0)) if (norm > 0).any() else 0
        return seg[first] / norm[first] if norm[first] > 0 else np.array([0.0, 1.0])

    def end_direction(self) -> np.ndarray:
        """The unit direction of the last segment of non-zero length."""
        seg = np.diff(self.points, axis=0)
        norm = np.linalg.norm(seg, axis=1)
        last = len(norm) - 1 - int(np.argmax(norm[::-1] > 0))
        return seg[last] / norm[last] if norm[last] > 0 else np.zeros(2)


def search(walker: Walker, path: Path, s0: float, horizon: int, budget: int = 60_000,
           seed: list[int] | tuple = (), pace: float | None = None,
           deadline: float | None = None) -> list[int]:
    """The moves of the walk of ``horizon`` frames whose root follows ``path`` (from progress
    ``s0``) best, by depth-first branch and bound.

    The first bound is a complete walk: ``seed`` (moves legal from the walker's node, such as
    the uncommitted rest of the previous search's best walk) extended greedily to the horizon.
    ``pace``: the progress per frame expected (None: the pace of the style the path asks for
    there, else the capture's median; 0 scores no lag). A frame of another style than the path
    asks for at its progress costs ``STYLE_SECONDS`` of travel off the path, squared.
    A partial walk is dropped as soon as its error reaches the best complete one, and also when
    another partial walk has already reached the same node after the same number of frames with
    the same placement (to a tenth of a frame's travel and a degree) for no more error: the two
    have the same futures. Children are tried cheapest error per frame first. At most
    ``budget`` partial walks are expanded, and none after ``deadline`` (a time.monotonic()
    moment: live play, whose next commit is due); the best found by then is used."""
    start = (walker.node, walker.place, walker.last, s0)
    quantum = 0.1 * max(walker.takes.mean_speed(), 1e-9)

    roots_of, options, follow = walker.roots_of, walker.options, path.follow
    by_arc, point = path.by_arc, path.point
    breaks = [b for b, _ in path.styles]
    wanted = [walker.styles.index(label) for _, label in path.styles]
    mismatch = (STYLE_SECONDS * walker.takes.motions[0].fps * walker.takes.median_speed()) ** 2
    expect = _expected_progress(walker, path, s0, horizon, pace)
    lagged = pace != 0.0

    def step(state, used, move):
        node, place, (lx, lz), s = state
        points, nxt, after = roots_of(node, place, move)
        codes = walker.styles_of(node, move) if breaks else None
        err = 0.0
        for f, (wx, wz) in enumerate(points):
            if by_arc:  # follow()'s arc length, inlined: a live steering commit must keep up
                s += math.hypot(wx - lx, wz - lz)
                px, pz = point(s)
            else:
                s, px, pz = follow(s, lx, lz, wx, wz)
            lx, lz = wx, wz
            if used + f < horizon:  # frames past the horizon are not scored
                err += (wx - px) ** 2 + (wz - pz) ** 2
                lag = expect[used + f] - s if lagged else 0.0
                if lag > 0.0:
                    err += LAG_WEIGHT * lag * lag
                if codes is not None:
                    k = bisect.bisect_right(breaks, s) - 1
                    if k >= 0 and codes[f] != wanted[k]:
                        err += mismatch
        return err, len(points), (nxt, after, (lx, lz), s)

    # the incumbent: the seed, then the cheapest next move until the horizon
    state, used, cost, moves = start, 0, 0.0, []
    for move in seed:
        if used >= horizon or move not in walker.options(state[0]):
            break
        err, n, state = step(state, used, move)
        cost, used = cost + err, used + n
        moves.append(move)
    while used < horizon and walker.options(state[0]):
        err, n, state, move = min((step(state, used, m) + (m,) for m in walker.options(state[0])),
                                  key=lambda c: c[0] / c[1])
        cost, used = cost + err, used + n
        moves.append(move)
    best = [cost, moves]
    seen: dict[tuple, float] = {}
    expanded = [0]

    def visit(state, used, cost, moves):
        if used >= horizon or not options(state[0]):
            if cost < best[0]:
                best[0], best[1] = cost, list(moves)
            return
        node, place = state[0], state[1]
        key = (node, used, round(place[1] / quantum), round(place[2] / quantum),
               round(math.degrees(place[0])))
        if seen.get(key, math.inf) <= cost:
            return
        seen[key] = cost
        children = [step(state, used, m) + (m,) for m in options(node)]
        for err, n, nxt, move in sorted(children, key=lambda c: c[0] / c[1]):
            if cost + err >= best[0] or expanded[0] >= budget:
                continue
            if deadline is not None and time.monotonic() > deadline:
                continue
            expanded[0] += 1
            moves.append(move)
            visit(nxt, used + n, cost + err, moves)
            moves.pop()

    visit(start, 0, 0.0, [])
    return best[1]


def _expected_progress(walker: Walker, path: Path, s0: float, horizon: int,
                       pace: float | None) -> list[float]:
    """The progress expected after each frame of the horizon from ``s0``: ``pace`` a frame, or
    (None) the pace of the style the path asks for where the expected progress is (the
    capture's median pace where it asks for none)."""
    if pace is not None:
        return [s0 + pace * (f + 1) for f in range(horizon)]
    median = walker.takes.median_speed()
    out, s = [], s0
    for _ in range(horizon):
        label = path.style(s)
        s += median if label is None else walker.style_pace[walker.styles.index(label)]
        out.append(s)
    return out


def style_shares(path: Path, progress: np.ndarray, frame_styles: list[str]):
    """Per style stretch of ``path``: (label, output frames whose progress lies in it, the
    share of those showing a source frame of that style). ``progress``: per output frame, as
    :meth:`Path.errors` gives it; a stretch runs to the next one's start (the last one to the
    end and on)."""
    bounds = [b for b, _ in path.styles] + [math.inf]
    styles = np.array(frame_styles)
    out = []
    for (start, label), stop in zip(path.styles, bounds[1:]):
        inside = (progress >= start) & (progress < stop)
        n = int(inside.sum())
        out.append((label, n, float((styles[inside] == label).mean()) if n else 0.0))
    return out


def fit_path(walker: Walker, path: Path, frames: int, horizon: int, commit: int,
             timings: list | None = None, budget: int = SEARCH_BUDGET) -> None:
    """Follow ``path`` until the root's progress (:meth:`Path.follow`) reaches its end or
    ``frames`` are out. The character is first placed on the path's start, facing along it
    (on a frame of the style the path starts with, if it names one).
    The output ends at the frame that reaches the path's end: the commit that got there may
    have played on past it (the walker's own state is then past the output's end; the fit is
    over). ``commit``: frames played per search, at most ``horizon // FIT_COMMIT_PARTS``.
    ``budget``: partial walks expanded per search."""
    commit = max(1, min(commit, horizon // FIT_COMMIT_PARTS))
    missing = sorted({label for _, label in path.styles} - set(walker.styles))
    if missing:
        raise ValueError(f"the path asks for style(s) {', '.join(missing)} that no take has "
                         f"(the takes': {', '.join(walker.styles)})")
    walker.face(path.points[0], path.direction(), path.style(0.0))
    rest: list[int] = []
    s, (lx, lz), end = 0.0, walker.last.tolist(), frames
    while len(walker.out.frames) < end:
        t0 = time.perf_counter()
        moves = search(walker, path, s, horizon, budget, seed=rest)
        if timings is not None:
            timings.append(time.perf_counter() - t0)
        if not moves:  # a dead end: nothing more can be played
            break
        done = played = 0
        for move in moves:
            n = walker.play(move)
            for f, (x, z) in enumerate(p.tolist() for p in walker.out_roots(n)):
                s, lx, lz = path.follow(s, lx, lz, x, z)[0], x, z
                if s >= path.length:
                    end = min(end, len(walker.out.frames) - n + f + 1)
            done, played = done + n, played + 1
            if done >= commit or len(walker.out.frames) >= end:
                break
        rest = moves[played:]
    walker.out.truncate(min(frames, end))


class StickDriver:
    """Live steering, one commit at a time: before each commit the stick ((right, forward),
    or None at rest) turns the character: its angle off forward, taken clockwise seen from
    above (to the character's right, +y up), turns the current heading, and a straight path
    that way from the root is fitted as above. Held right, the character keeps turning right.
    With the stick at rest the walk takes one random branch. Offline (:func:`steer_walk`) and
    live playback step it the same way, so what a test steers is what a visitor steers."""

    def __init__(self, walker: Walker, horizon: int, commit: int, rng: np.random.Generator,
                 search_seconds: float | None = None):
        """``search_seconds``: live play's bound on one search (its commit must be ready
        before the poses before it are shown); None offline, where only the budget bounds it
        and the same stick gives the same walk."""
        self.walker, self.horizon, self.commit, self.rng = walker, horizon, commit, rng
        self.search_seconds = search_seconds
        self.reach = 2.0 * horizon * walker.takes.mean_speed()
        self.rest: list[int] = []

    def step(self, stick: tuple | None) -> bool:
        """Play at least one frame more, steered by ``stick``; False at a dead end."""
        w = self.walker
        if stick is None:
            options = w.options(w.node)
            w.play(sample_next(np.array(options), np.ones(len(options)), self.rng))
            self.rest = []
            return True
        yaw = w.heading() - float(np.arctan2(stick[0], stick[1]))
        path = Path([w.last, w.last + self.reach * np.array([np.sin(yaw), np.cos(yaw)])], True)
        deadline = (None if self.search_seconds is None
                    else time.monotonic() + self.search_seconds)
        moves = search(w, path, 0.0, self.horizon, seed=self.rest, pace=0.0, deadline=deadline)
        if not moves:
            return False
        done = played = 0
        for move in moves:
            done += w.play(move)
            played += 1
            if done >= self.commit:
                break
        self.rest = moves[played:]
        return True


def steer_walk(walker: Walker, frames: int, stick: Callable[[int], tuple | None],
               horizon: int, commit: int, rng: np.random.Generator) -> None:
    """Offline steering: ``stick(output frame)`` is read before each :class:`StickDriver` step."""
    driver = StickDriver(walker, horizon, commit, rng)
    while len(walker.out.frames) < frames and driver.step(stick(len(walker.out.frames))):
        pass
    del walker.out.frames[frames:], walker.out.trans[frames:], walker.out.rot[frames:]
