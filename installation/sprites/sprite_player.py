"""One sprite playing on a canvas: which repertoire frame it shows and where.

Each output frame moves the sprite by the velocity of the frame it shows,
``x[t+1] = x[t] + v[frame[t]]``, so its feet (or fins) never skate; then the next frame is
drawn among the shown frame's candidates by the blended future cost of the wanted direction
(:mod:`installation.sprites.tables`), P ~ exp(-excess / sigma), with the texture core's Markov
step. Two terms join the future cost here, per candidate, because they depend on where the
sprite is: frames that would put its picture past an edge of the canvas are refused, and frames
that would carry it into another sprite within a third of a second cost more (the collision
term of Schodl and Essa's controlled sprites). A jump crossfades the RGBA sprites with the
core's :class:`~installation.texture.player.Crossfader`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.errors import UserError
from installation.sprites.clearance import DWELL, shortfall
from installation.sprites.model import SpriteModel, headings, sharp_turns, turns
from installation.sprites.steer import split
from installation.texture.fades import fade_length
from installation.texture.markov import sample_next
from installation.texture.player import Crossfader

COLLISION_WEIGHT = 20.0  # mean costs for a candidate that runs straight into another sprite
LOOKAHEAD = 10  # frames over which a candidate's velocity is followed for the collision term
RECOVERY_AHEAD = (1, 5, 15)  # frames ahead at which a recovery frame's motion is checked
WALL_AHEAD = (5, 15)  # frames ahead at which a candidate's own motion is checked against the
WALL_WEIGHT = 15.0  # walls: mean costs per sprite radius of overshoot there (it turns early:
# a jump may turn the sprite only as fast as it turns, so it cannot wait for the wall)
STUCK = 2  # recoveries in a row after which the sprite is pinned and must get off the walls
URGENT_DWELL = 1  # the dwell where the sprite's own way on meets a wall within NEAR frames
# and a jump within the turn limit does not: one that waits the whole DWELL there drifts on
# into the band along the wall
PINNED_SECONDS = 1.0  # a wandering sprite forced to jump (its own next frame would cross a
PINNED_SHARE = 0.5  # wall, or nothing plays on) on this share of the frames of that long
# is pinned at a wall its clip cannot turn from on this canvas: the player says so, once
FADE_STRICTNESS = 2.0  # a jump's distance in frame steps is this many times its core's: whole
# fades up to half a step, a cut from one (between sprite poses one and a half steps apart a
# one-frame dissolve already shows two tails: 2.1 times a frame step's disagreeing pixels)


@dataclass(frozen=True)
class SpriteStep:
    """One output frame of a sprite: repertoire frames ``a`` blended towards ``b`` by
    ``weight``, the player's frame (whose velocity moves it on) and the centroid's place."""

    a: int
    b: int
    weight: float
    frame: int
    pos: tuple[float, float]
    jumped: bool = False


class SpritePlayer:
    def __init__(self, model: SpriteModel, size: tuple[int, int], start=None, seed: int = 0,
                 crossfade: int = 3, frame: int | None = None, dwell: int = DWELL,
                 fade_strictness: float | None = FADE_STRICTNESS, hold_heading: bool = True,
                 say=None):
        self.model, self.size = model, (int(size[0]), int(size[1]))
        reach = model.reach
        if reach[2] - reach[0] >= self.size[0] or reach[3] - reach[1] >= self.size[1]:
            raise UserError(f"the sprite is {reach[2] - reach[0]:.0f}x{reach[3] - reach[1]:.0f}"
                            f" pixels; a {self.size[0]}x{self.size[1]} canvas cannot hold it")
        self.pos = np.array(start if start is not None else (self.size[0] / 2, self.size[1] / 2),
                            np.float64)
        self.frame = model.start_frame() if frame is None else int(frame)
        self.rng = np.random.default_rng(seed)
        self.fader = Crossfader(crossfade, model.frames,
                                fades=None if fade_strictness is None else self._fade_length)
        self.fade_strictness = fade_strictness
        self.dwell, self.since = int(dwell), int(dwell)
        self._stuck = 0  # recovery jumps in a row
        self.dead_ends = 0  # frames where no candidate kept the heading (or the canvas)
        # nobody steers (the pilot says so): a dwell after each jump and the walls seen
        # coming, so a wandering sprite neither hops nor gets pinned at a wall flipping back
        # and forth; a stick or a target is followed as quickly as the clip allows
        self.wandering = False
        self.pinned: str | None = None  # the one line saying where and why it was pinned
        self.say = say  # called once with that line (None: kept in ``pinned`` only)
        self._forced: list[int] = []  # output frames of its recent forced jumps
        self._clock = 0  # output frames played
        # heading continuity: a jump turning the sprite further at once than the subject
        # turns in TURN_SLACK frames (the model's turn_limit) is priced in the tables, and a
        # wandering sprite (whose pilot turns it from the walls early, so that its own turns
        # take it round, and who plans from the room its ways on need from the walls) never
        # takes one while anything else plays on (``hold_heading``; without that look-ahead
        # a hard limit pinned a fish at the walls, 8 jumps a second); where nothing else
        # does (a snap from a wall or a true dead end, counted in ``dead_ends``) and in a
        # recovery it takes the one that keeps it on the canvas
        self.max_turn = model.turn_limit
        self.hold_heading = hold_heading
        self._headings = headings(model.velocity, model.present)
        self._segments = model.clip.segments()
        self._last = SpriteStep(self.frame, self.frame, 0.0, self.frame, tuple(self.pos))
        self.pos = self._inside(self.pos, self.frame)

    @property
    def velocity(self) -> np.ndarray:
        return self.model.velocity[self.frame]

    def _fade_length(self, previous: int, frame: int) -> int:
        """The crossfade of a jump: whole where the two poses match within half a frame step,
        shorter up to one, a cut beyond (a dissolve of two unlike poses is a double exposure:
        two eyes, two tails; a cut between poses one step apart is a frame played ahead); a
        jump that is not a candidate (a recovery) is a cut."""
        c = self.model.costs
        row = np.flatnonzero(c.dst[previous] == frame)
        if not row.size or not np.isfinite(c.cost[previous, row[0]]) or c.step <= 0:
            return 0
        return fade_length(self.fade_strictness * float(c.cost[previous, row[0]]) / c.step,
                           self.fader.k)

    def _turns(self, i: int, dst: np.ndarray) -> np.ndarray:
        """Whether landing on ``dst`` from frame ``i`` turns the sprite further at once than
        the subject itself turns in ``TURN_SLACK`` frames (both moving: a still frame has no
        heading to keep): a recovery takes such a frame last."""
        return sharp_turns(self._headings, i, dst, self.max_turn)

    def current(self) -> SpriteStep:
        return self._last

    def _inside(self, pos: np.ndarray, frame: int) -> np.ndarray:
        """``pos`` moved the least that puts ``frame``'s picture on the canvas (only a start
        place given too near an edge needs it)."""
        e = self.model.extents[frame]
        lo = -e[:2]
        hi = np.array(self.size) - e[2:]
        out = np.clip(pos, lo, np.maximum(lo, hi))
        self._last = SpriteStep(self.frame, self.frame, 0.0, self.frame, tuple(out))
        return out

    def _fits(self, pos: np.ndarray, dst: np.ndarray) -> np.ndarray:
        """Whether frames ``dst`` shown at ``pos``, and moved on by their own velocity, keep
        their pictures on the canvas."""
        nxt = pos + self.model.velocity[dst]
        return (self._overshoot(pos, dst) == 0) & (self._overshoot(nxt, dst) == 0)

    def _collision(self, pos: np.ndarray, dst: np.ndarray, others) -> np.ndarray:
        if others is None or not len(others[0]):
            return np.zeros(len(dst))
        centres, radii = others
        ahead = pos + LOOKAHEAD * self.model.velocity[dst]
        gap = ahead[:, None, :] - centres[None, :, :]
        dist = np.hypot(gap[..., 0], gap[..., 1])
        cost = (np.clip(1.0 - dist / (self.model.radius + radii[None, :]), 0.0, None) ** 2)
        return COLLISION_WEIGHT * self.model.costs.unit * cost.sum(axis=1)

    def _overshoot(self, pos: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """How far (pixels, summed over the four edges) the pictures of ``frames`` shown at
        ``pos`` (one place, or one per frame) reach past the canvas."""
        e = self.model.extents[frames]
        p = np.broadcast_to(pos, (len(frames), 2))
        w, h = self.size
        return (np.maximum(0, -(p[:, 0] + e[:, 0])) + np.maximum(0, -(p[:, 1] + e[:, 1]))
                + np.maximum(0, p[:, 0] + e[:, 2] - w) + np.maximum(0, p[:, 1] + e[:, 3] - h))

    def _reach_over(self, p: np.ndarray) -> np.ndarray:
        """How far (pixels, summed over the edges) the sprite's reach (all its frames'
        pictures together) shown at places ``p`` (K x 2) lies past the canvas."""
        r = self.model.reach
        w, h = self.size
        return (np.maximum(0, -(p[:, 0] + r[0])) + np.maximum(0, -(p[:, 1] + r[1]))
                + np.maximum(0, p[:, 0] + r[2] - w) + np.maximum(0, p[:, 1] + r[3] - h))

    def _wall_ahead(self, pos: np.ndarray, dst: np.ndarray) -> np.ndarray:
        """What candidates ``dst`` cost for swimming, by their own motion, further into the
        band along the walls where the sprite could not take every pose (its reach past a
        wall) within a few frames; those swimming out of it gain as much. A sprite turns
        only as fast as it turns, and turning swings its tail out: one that skims a wall
        with its own frame's picture cannot turn away from it, and is pinned there."""
        m = self.model
        here = float(self._reach_over(pos[None, :])[0])
        over = sum(self._reach_over(pos + k * m.velocity[dst]) - here for k in WALL_AHEAD)
        return WALL_WEIGHT * m.costs.unit * over / max(m.radius, 1.0)

    def _recover(self, pos: np.ndarray, blend) -> int:
        """The frame to jump to when no candidate will do: of the frames whose picture fits
        here (else that overshoot least), those whose own motion keeps it on the canvas for
        longest, and of those the cheapest to land on."""
        m = self.model
        every = np.flatnonzero(m.present)
        now = self._overshoot(pos, every)
        ahead = sum(self._overshoot(pos + h * m.velocity[every], every) for h in RECOVERY_AHEAD)
        land = m.tables.landing(blend, every)
        worst = np.max(land[np.isfinite(land)]) if np.isfinite(land).any() else 0.0
        land = np.where(np.isfinite(land), land, worst + 1.0)
        turns = self._turns(self.frame, every)
        if self._stuck < STUCK:
            return int(every[np.lexsort((land, turns, ahead, now))[0]])
        # pinned (in a corner, every frame a recovery): the frame whose own motion takes it
        # off the walls soonest, kept on the canvas once (a skate, once, not a freeze)
        return int(every[np.lexsort((land, now, ahead))[0]])

    def _watch_pinned(self, pos: np.ndarray) -> None:
        """Count a forced jump, and say once, in one line with the numbers, when they come on
        ``PINNED_SHARE`` of the frames for ``PINNED_SECONDS``: the clip cannot turn the
        sprite from that wall on this canvas (its turns swing it past the wall, or come
        only heading into it), so what the visitor sees is a hop along the wall, not a fault
        the player can mend."""
        window = max(int(round(PINNED_SECONDS * self.model.clip.fps)), 2)
        self._forced = [t for t in self._forced if t > self._clock - window] + [self._clock]
        if self.pinned is not None or len(self._forced) < PINNED_SHARE * window:
            return
        r = self.model.reach
        gaps = (pos[0] + r[0], pos[1] + r[1], self.size[0] - pos[0] - r[2],
                self.size[1] - pos[1] - r[3])
        wall = ("left", "top", "right", "bottom")[int(np.argmin(gaps))]
        self.pinned = (
            f"the sprite cannot turn from the {wall} wall of its {self.size[0]}x{self.size[1]}"
            f" canvas: {len(self._forced)} of {window} frames a forced jump at"
            f" ({pos[0]:.0f}, {pos[1]:.0f}), {self.dead_ends} dead ends so far; its clip turns"
            f" at most {np.degrees(self.model.turn_rate):.1f} degrees a frame and it is"
            f" {r[2] - r[0]:.0f}x{r[3] - r[1]:.0f} px: a larger canvas, or a clip where the"
            f" subject turns more ways, gives it room")
        if self.say is not None:
            self.say(self.pinned)

    def _hold_heading(self, i: int, pos: np.ndarray, dst: np.ndarray, ok: np.ndarray,
                      near: np.ndarray, far: np.ndarray, blend):
        """(a frame to snap to, or None; the candidates left) for a wandering sprite.

        Heading continuity, hard: a jump turns the sprite no more than the subject turns in a
        frame where any does, no more than the model's limit where none does; and of those,
        one whose ways on keep it off the walls for ``FAR`` frames, else for ``NEAR``
        (``near``, ``far``: the candidates' shortfalls of room). Where nothing within the
        limit keeps it off them for ``NEAR`` frames, the clip has no turn from that wall
        there, and it snaps (:meth:`_snap`) once, now, to a frame that turns it away, rather
        than swim on into the wall and hop along it. Where no frame keeps it off either, it
        takes the candidate within the limit that meets a wall last, and where none is
        within the limit (a true dead end), any. Snaps and true dead ends are counted in
        ``dead_ends``."""
        turn = turns(self._headings, i, dst)
        turn[0] = 0.0  # the successor is the clip itself
        limits = [ok & (turn <= limit + 1e-9) for limit in (self.model.turn_rate, self.max_turn)]
        for kept in [t & (far == 0) for t in limits] + [t & (near == 0) for t in limits]:
            if kept.any():
                return None, kept
        snap = self._snap(i, pos, dst[ok], blend)
        if snap is None:
            for kept in limits:
                if kept.any():
                    return None, kept & (near <= near[kept].min() + 1e-9)
        self.dead_ends += 1
        return snap, ok

    def _snap(self, i: int, pos: np.ndarray, listed: np.ndarray, blend) -> int | None:
        """The frame a sprite no turn within the limit keeps off the walls jumps to: of the
        frames that fit here and keep it off them for ``FAR`` frames (else ``NEAR``), those
        that turn it least (within one frame's turn rate of the least), a candidate
        (``listed``, crossfaded where its pose matches) before any other, then the one the
        wanted direction's tables like best; None where no frame keeps it off."""
        m = self.model
        every = np.flatnonzero(m.present & (np.arange(m.frames) != i))
        fits = self._fits(pos, every)
        for need in m.walls[::-1]:
            land = every[fits & (shortfall(need, every, 0, pos, self.size) == 0)]
            if land.size:
                break
        else:
            return None
        turn = turns(self._headings, i, land)
        land = land[turn <= turn.min() + m.turn_rate]
        mine = np.isin(land, listed)
        land = land[mine] if mine.any() else land
        return int(land[np.argmin(m.tables.landing(blend, land))])

    def advance(self, want: np.ndarray | None, others=None) -> SpriteStep:
        """One output frame. ``want``: the wanted vector (direction times magnitude, at most 1;
        zero: keep still where the clip allows; None: free play). ``others``: (centres M x 2,
        radii M) of the other sprites, or None."""
        m, i = self.model, self.frame
        pos = self.pos + m.velocity[i]
        if want is None:
            blend = m.tables.blend(None)
        else:
            u, mag = split(np.asarray(want, np.float64))
            blend = m.tables.blend(u, mag) if u is not None else [(1.0, m.tables.still)]
        dst = m.costs.dst[i]
        score = (m.costs.cost_p[i] + m.tables.landing(blend, dst)
                 + self._collision(pos, dst, others))
        if self.wandering:
            score = score + self._wall_ahead(pos, dst)
        ok = np.isfinite(score) & m.present[dst] & self._fits(pos, dst)
        succ = dst[0] == i + 1 and ok[0]
        plan = self.wandering and self.hold_heading
        if plan:  # the walls ahead, as the repertoire's own ways on meet them
            after = np.where(dst == i + 1, self.since + 1, 0)
            near, far = (shortfall(need, dst, after, pos, self.size) for need in m.walls)
            urgent = succ and near[0] > 0 and (ok[1:] & (near[1:] == 0)).any()
        if succ and self.wandering and self.since < (URGENT_DWELL if plan and urgent
                                                      else self.dwell):
            ok[1:] = False  # a jump just happened: play on for a while
        forced = None
        if plan and ok.any():
            forced, ok = self._hold_heading(i, pos, dst, ok, near, far, blend)
        if forced is not None:
            nxt = forced
            self._stuck = 0
        elif ok.any():
            excess = score[ok] - score[ok].min()
            nxt = sample_next(dst[ok], np.exp(-excess / m.sigma), self.rng)
            self._stuck = 0
        else:  # a recovery jump: nothing from here keeps the sprite on the canvas, or plays on
            nxt = self._recover(pos, blend)
            self._stuck += 1
            self.dead_ends += 1
        for a0, a1 in self._segments:
            if a0 <= i < a1:
                self.fader.within = (a0, a1 - 1)
        over = self._overshoot(pos, np.array([nxt]))[0]
        if over > 0:  # the last resort: the picture is kept on the canvas, skating this once
            e = m.extents[nxt]
            pos = np.clip(pos, -e[:2], np.maximum(-e[:2], np.array(self.size) - e[2:]))
        jumped = nxt != i + 1
        self.since = 0 if jumped else self.since + 1
        self._clock += 1
        if self.wandering and jumped and not succ:
            self._watch_pinned(pos)
        shown = self.fader.feed(nxt, jumped, i)
        self.frame, self.pos = nxt, pos
        self._last = SpriteStep(shown.a, shown.b, shown.weight, nxt, (float(pos[0]),
                                                                       float(pos[1])), jumped)
        return self._last
