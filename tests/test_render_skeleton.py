"""The stick-figure renderer: the walker fixture drawn headless, found again by its colours."""
from __future__ import annotations

import numpy as np
import pytest

from installation.motion.bvh import joint_positions, parse_bvh
from mocap.walker import walker
from render.skeleton import BONE, GRID, GROUND, JOINT, SKY, SkeletonRenderer, bgr

SIZE = (160, 120)


@pytest.fixture(scope="module")
def walk():
    motion = parse_bvh(walker()[0])
    p = joint_positions(motion)
    return motion.skeleton.parents, p, float(p[..., 1].min()), float(np.ptp(p[..., 1], 1).max())


def figure_pixels(image: np.ndarray) -> np.ndarray:
    """(x, y) of every pixel in the bone or joint colour."""
    mask = np.all(image == bgr(BONE), -1) | np.all(image == bgr(JOINT), -1)
    ys, xs = np.nonzero(mask)
    return np.column_stack([xs, ys])


def test_the_figure_is_drawn_where_its_joints_project_and_moves_with_its_root(gl, walk):
    parents, p, ground, height = walk
    with SkeletonRenderer(gl, parents, SIZE, height=height, ground_y=ground) as fig:
        # a camera that stays put while the walker walks 2 m straight ahead (+z)
        target = [0.0, ground + height / 2, 100.0]
        centres, roots = [], []
        for f in (0, 25, 50):
            fig.draw(p[f], target=target)
            image = fig.read()
            assert image.shape == (SIZE[1], SIZE[0], 3) and image.dtype == np.uint8
            px = figure_pixels(image)
            assert len(px) > 40
            joints = fig.project(p[f])
            lo, hi = px.min(0), px.max(0)
            assert np.all(joints >= lo - 3) and np.all(joints <= hi + 3)  # the whole figure
            assert np.all(lo >= joints.min(0) - 4) and np.all(hi <= joints.max(0) + 4)
            centres.append(px.mean(0))
            roots.append(fig.project(p[f, 0]))
        moved, expected = centres[-1] - centres[0], roots[-1] - roots[0]
        assert np.linalg.norm(expected) > 15  # the root crosses a good part of the picture
        assert np.linalg.norm(moved - expected) < 0.2 * np.linalg.norm(expected)


def test_sky_ground_and_grid_are_there_and_the_following_camera_keeps_the_figure_centred(
        gl, walk):
    parents, p, ground, height = walk
    with SkeletonRenderer(gl, parents, SIZE, height=height, ground_y=ground) as fig:
        grounds = []
        for f in (0, 40, 80):
            fig.draw(p[f])  # the camera follows the root
            image = fig.read()
            assert np.all(image[0] == bgr(SKY))  # the top row is sky
            bottom = image[-SIZE[1] // 4:].reshape(-1, 3)
            is_ground = np.all(bottom == bgr(GROUND), -1)
            is_grid = np.all(bottom == bgr(GRID), -1)
            assert is_ground.mean() > 0.5 and is_grid.mean() > 0.01  # a plane with grid lines
            centre = figure_pixels(image).mean(0)
            assert np.linalg.norm(centre - np.array(SIZE) / 2) < 0.15 * SIZE[0]
            grounds.append(image[-SIZE[1] // 4:])
        # the root travelled over 3 m: the grid under the figure has moved
        assert np.linalg.norm(p[80, 0, [0, 2]] - p[0, 0, [0, 2]]) > 300
        assert (grounds[0] != grounds[1]).any() and (grounds[1] != grounds[2]).any()
