"""Path fitting on paths not made from the capture: the root stays near the path, arrives at
its end, and the output ends there even when more frames were asked for."""
from __future__ import annotations

import numpy as np
import pytest

from installation.motion.blend import Takes
from installation.motion.bvh import parse_bvh
from installation.motion.graph import build_graph
from installation.motion.path import Path, fit_path
from installation.motion.synthesis import Walker
from mocap.paths import shape
from mocap.walker import walker


@pytest.fixture(scope="module")
def graph():
    text, _ = walker()
    return build_graph(Takes.load([parse_bvh(text)]), 10)


def test_progress_follows_the_path_not_the_roots_own_arc_length():
    path = Path([[0.0, 0.0], [0.0, 100.0], [100.0, 100.0]])
    # a root that swings 30 to the side and back has travelled 82, but progressed 50
    root = np.array([[0.0, 0.0], [0.0, 10.0], [30.0, 30.0], [0.0, 50.0]])
    progress, err = path.errors(root)
    assert np.allclose(progress, [0, 10, 30, 50]) and np.allclose(err, [0, 0, 30, 0])
    # a step is taken along the direction where it starts; the point is then past the corner
    assert np.allclose(path.follow(95.0, 0.0, 95.0, 0.0, 105.0), (105.0, 5.0, 100.0))
    assert path.follow(100.0, 0.0, 100.0, 0.0, 90.0)[0] == 100.0  # never backwards


@pytest.mark.parametrize("name", ["arc", "s", "zigzag"])
def test_a_path_not_from_the_capture_is_followed_to_its_end(graph, name):
    path = Path(shape(name, 2400.0) + [300.0, -200.0])
    w = Walker(graph, 0)
    fit_path(w, path, 9000, 60, 15)
    root = np.array([t[0][[0, 2]] for t in w.out.trans])
    progress, err = path.errors(root)
    assert np.sqrt((err ** 2).mean()) <= 0.05 * path.length
    assert np.linalg.norm(root[-1] - path.points[-1]) <= 0.05 * path.length
    # it ends on the frame that arrives, long before the 9,000 frames asked for
    assert progress[-1] >= path.length > progress[-2] and len(root) < 1.2 * path.length / 4.0


@pytest.mark.parametrize("x", [1e300, -2e9])
def test_a_path_point_beyond_any_room_is_refused(tmp_path, x):
    """1e300 passed as finite: the fit's squared distances overflowed, numpy's warnings on
    stderr and a walk that went nowhere, exit code 0."""
    import json

    from installation.commands.motion import read_path
    from installation.errors import UserError
    path = tmp_path / "far.json"
    path.write_text(json.dumps({"points": [[0, 0], [x, 0]]}))
    with pytest.raises(UserError, match="points must lie within 1e\\+09 of the origin"):
        read_path(str(path))
    path.write_text(json.dumps({"points": [[0, 0], [300, 0]]}))
    assert read_path(str(path)).points.shape == (2, 2)
