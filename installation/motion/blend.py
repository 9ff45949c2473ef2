"""The takes a motion graph is built on, and the blend that a transition plays.

A blend runs over the transition's window: root positions and orientations of the joined take
are first moved by the ground transform that aligns its window with the left one, then every
joint's local rotation is slerped, and positions interpolated, with an ease curve (smoothstep,
so the blend starts and ends with zero slope: no kink at either end).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from installation.errors import UserError
from installation.motion.bvh import Motion, forward_kinematics, local_transforms
from installation.motion.rotations import axis_matrix, slerp_matrices
from installation.motion.window_distance import apply_ground


class SkeletonMismatch(UserError):
    pass


@dataclass
class Takes:
    """One or more BVH takes of the same skeleton, with frames numbered globally."""

    motions: list[Motion]
    positions: list[np.ndarray]  # per take (F, J, 3) joint positions
    trans: list[np.ndarray]  # per take (F, J, 3) local translations
    rot: list[np.ndarray]  # per take (F, J, 3, 3) local rotations
    starts: np.ndarray  # global index of each take's first frame

    @classmethod
    def load(cls, motions: list[Motion]) -> "Takes":
        first = motions[0]
        for m in motions[1:]:
            if [(j.name, j.parent, tuple(j.channels)) for j in m.skeleton.joints] != \
                    [(j.name, j.parent, tuple(j.channels)) for j in first.skeleton.joints]:
                raise SkeletonMismatch(f"{m.name} has another skeleton than {first.name}; "
                                       f"one graph needs takes of one skeleton")
            if abs(m.frame_time - first.frame_time) > 1e-6 * first.frame_time:
                raise SkeletonMismatch(f"{m.name} has frame time {m.frame_time:g} s, "
                                       f"{first.name} {first.frame_time:g} s; resample first")
        trans, rot, pos = [], [], []
        for m in motions:
            t, r = local_transforms(m)
            trans.append(t)
            rot.append(r)
            pos.append(forward_kinematics(m.skeleton, t, r)[0])
        starts = np.concatenate([[0], np.cumsum([m.frames for m in motions])])
        return cls(motions, pos, trans, rot, starts)

    @property
    def skeleton(self):
        return self.motions[0].skeleton

    @property
    def joints(self) -> int:
        return self.positions[0].shape[1]

    @property
    def nodes(self) -> int:
        return int(self.starts[-1])

    def frames(self, take: int) -> int:
        return self.motions[take].frames

    def node(self, take: int, frame: int) -> int:
        return int(self.starts[take] + frame)

    def locate(self, node: int) -> tuple[int, int]:
        take = int(np.searchsorted(self.starts, node, side="right") - 1)
        return take, int(node - self.starts[take])

    def has_successor(self, node: int) -> bool:
        take, frame = self.locate(node)
        return frame + 1 < self.frames(take)

    def mean_speed(self) -> float:
        """The root's mean ground distance per frame over all takes."""
        steps = np.concatenate([np.linalg.norm(np.diff(t[:, 0][:, [0, 2]], axis=0), axis=1)
                                for t in self.trans])
        return float(steps.mean())

    def median_speed(self) -> float:
        """The root's median ground distance per frame over all takes: the capture's pace."""
        return float(np.median(np.concatenate([
            np.linalg.norm(np.diff(t[:, 0][:, [0, 2]], axis=0), axis=1) for t in self.trans])))

    def step_limit(self, percentile: float) -> np.ndarray:
        """Per joint, that percentile of its frame-to-frame steps over all takes."""
        steps = np.concatenate([np.linalg.norm(np.diff(p, axis=0), axis=-1)
                                for p in self.positions])
        return np.percentile(steps, percentile, axis=0)


def ease(k: int) -> np.ndarray:
    """The joined take's weight over a k-frame blend: smoothstep, strictly inside (0, 1)."""
    s = np.arange(1, k + 1) / (k + 1)
    return s * s * (3 - 2 * s)


def blend_window(takes: Takes, t, k: int, with_ends: bool = False):
    """The k blended frames of transition ``t`` in the left take's coordinates: local
    translations (k, J, 3), local rotations (k, J, 3, 3) and joint positions (k, J, 3).
    ``with_ends`` adds the frame before (the left take's) and after (the joined take's)."""
    a, i0 = takes.locate(t.src)
    b, j_end = takes.locate(t.dst)
    i, j = i0 + 1, j_end - k
    steps = np.arange(-1, k + 1) if with_ends else np.arange(k)
    # an end frame that one take lacks has weight 1 (or 0) there: clamping its index is safe
    fa = np.clip(i + steps, 0, takes.frames(a) - 1)
    fb = np.clip(j + steps, 0, takes.frames(b) - 1)
    ta, ra = takes.trans[a][fa], takes.rot[a][fa]
    tb, rb = takes.trans[b][fb], takes.rot[b][fb]
    tb[:, 0] = apply_ground(tb[:, 0], t.theta, t.x0, t.z0)
    rb[:, 0] = axis_matrix("Y", np.float64(t.theta)) @ rb[:, 0]
    w = ease(k)
    if with_ends:
        w = np.concatenate([[0.0], w, [1.0]])
    trans = (1 - w)[:, None, None] * ta + w[:, None, None] * tb
    rot = slerp_matrices(ra, rb, np.broadcast_to(w[:, None], ra.shape[:2]))
    pos = forward_kinematics(takes.skeleton, trans, rot)[0]
    return trans, rot, pos
