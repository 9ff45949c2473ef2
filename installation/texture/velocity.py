"""Per-frame velocity: the mean optical flow of the pixels that move.

Direction control compares each frame's velocity with the direction a visitor asks for. Flow is
computed with OpenCV's DIS on small grey frames (about 160 pixels wide): enough to know which
way things move, and fast. Only moving pixels count, so a small object on a still background
gets its own speed rather than a tiny average. A pixel moves when its brightness changes between
the two frames by more than sensor and JPEG noise do: selecting by flow magnitude instead picks
up DIS's noise on flat background, and the aperture problem leaves flat object interiors at zero.
"""
from __future__ import annotations

import cv2
import numpy as np

FLOW_WIDTH = 160
CHANGE_LEVELS = 12  # grey-level change between frames that counts as motion, not noise
MIN_MOVING_FRACTION = 0.002
MIN_SIDE = 16  # pixels a side DIS is run on (its patches need 12)


def _small_grey(frame: np.ndarray, scale: float) -> np.ndarray:
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
    if scale == 1.0:
        return grey
    return cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)


def frame_velocities(frames: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """N x 2 velocities (x right, y down) in source pixels per frame.

    v_j is the motion from frame j to j+1; the last frame repeats the one before. With ``mask``
    only pixels inside it count (per-region control). Frames where almost nothing moves get 0.
    """
    n, h, w = frames.shape[:3]
    make = VelocityMaker(w, h, mask, capacity=n)
    for frame in frames:
        make.add(frame)
    return make.result()


class VelocityMaker:
    """:func:`frame_velocities` one frame at a time, as a clip is decoded: it keeps only the
    previous frame's small grey picture (``capacity``: the frames expected, grown if more)."""

    def __init__(self, width: int, height: int, mask: np.ndarray | None = None,
                 capacity: int = 0):
        h, w = height, width
        self.scale = min(1.0, max(FLOW_WIDTH / w, MIN_SIDE / h))  # a thin strip is not
        # shrunk to nothing
        self.blind = min(h, w) < MIN_SIDE  # DIS cannot match its patches in so few pixels:
        # nothing is seen to move, as in a clip where nothing moves
        self.dis = None if self.blind else cv2.DISOpticalFlow_create(
            cv2.DISOPTICAL_FLOW_PRESET_FAST)
        self.area = None
        if mask is not None and not self.blind:
            self.area = _small_grey((np.asarray(mask, np.float32) > 0.5).astype(np.uint8) * 255,
                                    self.scale) > 127
        self.vel = np.zeros((max(1, capacity), 2), np.float32)
        self.count = 0
        self.prev = None

    def add(self, frame: np.ndarray) -> None:
        if self.count == len(self.vel):
            self.vel = np.concatenate([self.vel, np.zeros_like(self.vel)])
        self.count += 1
        if self.blind:
            return
        cur = _small_grey(frame, self.scale)
        if self.prev is not None:
            flow = self.dis.calc(self.prev, cur, None)
            moving = cv2.absdiff(self.prev, cur) > CHANGE_LEVELS
            if self.area is not None:
                moving &= self.area
            if moving.mean() >= MIN_MOVING_FRACTION:
                self.vel[self.count - 2] = flow[moving].mean(axis=0) / self.scale
        self.prev = cur

    def result(self) -> np.ndarray:
        """N x 2 velocities of the frames added (the last repeats the one before)."""
        vel = self.vel[:self.count].copy()
        if self.count > 1:
            vel[-1] = vel[-2]
        return vel
