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
    scale = min(1.0, max(FLOW_WIDTH / w, MIN_SIDE / h))  # a thin strip is not shrunk to nothing
    if min(h, w) < MIN_SIDE:  # DIS cannot match its patches in so few pixels: nothing is seen
        return np.zeros((n, 2), np.float32)  # to move, as in a clip where nothing moves
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_FAST)
    area = None
    if mask is not None:
        area = _small_grey((np.asarray(mask, np.float32) > 0.5).astype(np.uint8) * 255,
                           scale) > 127
    vel = np.zeros((n, 2), np.float32)
    prev = _small_grey(frames[0], scale)
    for j in range(n - 1):
        cur = _small_grey(frames[j + 1], scale)
        flow = dis.calc(prev, cur, None)
        moving = cv2.absdiff(prev, cur) > CHANGE_LEVELS
        if area is not None:
            moving &= area
        if moving.mean() >= MIN_MOVING_FRACTION:
            vel[j] = flow[moving].mean(axis=0) / scale
        prev = cur
    if n > 1:
        vel[-1] = vel[-2]
    return vel
