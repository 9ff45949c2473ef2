"""Multi-style path fitting (issue 29, clause 4): a walk and a run in one graph, a path that
asks for a style per stretch, and a fit whose frames come from the asked-for style's take while
the root stays on the path and arrives at its end.

The run is generated, with a known answer: the walker fixture's gait at 1.6 times the cadence
with the same stride, so its root covers 1.6 times the ground a second (192 against 120 cm/s).
Both takes are 6 s (straight, left, straight, right, straight), half the fixture's default, so
that the graph (761 transitions) is searched in seconds.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import run_cli
from installation.motion.blend import Takes
from installation.motion.bvh import parse_bvh
from installation.motion.graph import build_graph
from installation.motion.path import Path, fit_path, style_shares
from installation.motion.synthesis import Walker
from mocap.paths import shape
from mocap.walker import walker

TURNS = [(1.0, 0.0), (1.5, 45.0), (1.0, 0.0), (1.5, -60.0), (1.0, 0.0)]
WALK = {"turns": TURNS}
RUN = {"speed": 192.0, "stride_hz": 1.6, "turns": TURNS}  # the walk's 120 cm/s and 1 Hz, 1.6x


@pytest.fixture(scope="module")
def graph():
    takes = Takes.load([parse_bvh(walker(**WALK)[0]), parse_bvh(walker(**RUN)[0])])
    return build_graph(takes, 10)


def thirds(name: str, order, length: float = 1800.0) -> tuple[np.ndarray, list]:
    """The points of path ``name`` and styles asking for ``order`` over thirds of its points."""
    points = shape(name, length) + [300.0, -200.0]
    n = len(points)
    return points, [(0, order[0]), (n // 3, order[1]), (2 * n // 3, order[2])]


def test_each_style_has_its_takes_frames_and_pace(graph):
    w = Walker(graph, 0, styles=["walk", "run"])
    assert w.styles == ["walk", "run"]
    walk_frames = graph.takes.frames(0)
    assert w.node_style == [0] * walk_frames + [1] * graph.takes.frames(1)
    # the root's median step: 120 and 192 cm/s at 30 fps
    assert np.allclose(w.style_pace, [4.0, 6.4], rtol=0.01)
    for t, codes in zip(graph.transitions, w.move_style):  # a blend shows one take, then the other
        left, joined = int(t.src >= walk_frames), int(t.dst >= walk_frames)
        assert codes[0] == left and codes[-1] == joined and len(codes) == graph.window + 1
        assert codes == sorted(codes) or codes == sorted(codes, reverse=True)


def test_a_path_asks_for_a_style_from_a_point_on():
    path = Path([[0, 0], [0, 100], [100, 100], [100, 0]], styles=[(1, "run"), (2, "walk")])
    assert [path.style(s) for s in (50.0, 100.0, 150.0, 200.0, 450.0)] == \
        [None, "run", "run", "walk", "walk"]
    progress = np.array([50.0, 120.0, 130.0, 210.0, 250.0, 300.0])
    shown = ["walk", "run", "walk", "walk", "walk", "run"]
    assert style_shares(path, progress, shown) == [("run", 2, 0.5), ("walk", 3, 2 / 3)]
    with pytest.raises(ValueError):
        Path([[0, 0], [0, 100]], styles=[(1, "run")])  # point 1 starts no segment


@pytest.mark.parametrize("name,order", [("s", ("walk", "run", "walk")),
                                        ("s", ("run", "walk", "run")),
                                        ("arc", ("run", "walk", "run")),
                                        # the run is asked for from a 90-degree corner on
                                        ("zigzag", ("run", "walk", "run"))])
def test_the_fit_walks_and_runs_where_the_path_says(graph, name, order):
    points, styles = thirds(name, order)
    path = Path(points, styles=styles)
    w = Walker(graph, 0, styles=["walk", "run"])
    fit_path(w, path, 9000, 60, 15)
    root = np.array([t[0][[0, 2]] for t in w.out.trans])
    progress, err = path.errors(root)
    shares = style_shares(path, progress, w.frame_styles())
    assert [label for label, _, _ in shares] == list(order)
    assert all(frames > 0 and share >= 0.9 for _, frames, share in shares), shares
    # a run stretch is covered in fewer frames than a walk stretch of the same length
    runs = [n for label, n, _ in shares if label == "run"]
    walks = [n for label, n, _ in shares if label == "walk"]
    assert max(runs) < min(walks)
    assert np.sqrt((err ** 2).mean()) <= 0.05 * path.length
    assert np.linalg.norm(root[-1] - path.points[-1]) <= 0.05 * path.length
    assert progress[-1] >= path.length > progress[-2]


def test_a_style_no_take_has_is_refused(graph):
    w = Walker(graph, 0, styles=["walk", "run"])
    with pytest.raises(ValueError, match="jog"):
        fit_path(w, Path([[0, 0], [0, 500]], styles=[(0, "jog")]), 100, 60, 15)


def write_path(tmp_path, doc) -> str:
    p = tmp_path / "p.json"
    p.write_text(json.dumps(doc))
    return str(p)


def test_the_command_labels_takes_and_reports_the_share_per_stretch(tmp_path):
    walk, run = tmp_path / "walk.bvh", tmp_path / "run.bvh"
    walk.write_text(walker(**WALK)[0])
    run.write_text(walker(**RUN)[0])
    points, styles = thirds("s", ("walk", "run", "walk"), 1200.0)
    ok = write_path(tmp_path, {"points": points.tolist(), "styles": styles})
    # labels from the file names
    res = run_cli("motion", str(walk), str(run), "--frames", "2000", "--path", ok, "--json",
                  timeout=900)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert [s[0] for s in summary["styles"]] == ["walk", "run", "walk"]
    assert all(share >= 0.9 for _, _, share in summary["styles"]), summary
    # labels given: the file names are then no styles
    res = run_cli("motion", str(walk), str(run), "--style", "slow", "--style", "fast",
                  "--frames", "10", "--path", ok)
    assert res.returncode == 2 and "walk" in res.stderr and "--style" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("styles,needle", [
    ([[0, "walk"], [0, "run"]], "ascending"),
    ([[3, "walk"]], "ascending"),
    ([["0", "walk"]], "point index"),
    ({"0": "walk"}, "point index"),
    ([[0, ""]], "point index"),
])
def test_bad_styles_are_one_line(tmp_path, styles, needle):
    walk = tmp_path / "walk.bvh"
    walk.write_text(walker(**WALK)[0])
    p = write_path(tmp_path, {"points": [[0, 0], [0, 300], [0, 800], [0, 1100]],
                              "styles": styles})
    res = run_cli("motion", str(walk), "--frames", "10", "--path", p)
    assert res.returncode == 2 and needle in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_style_count_and_matching_are_refused(tmp_path):
    walk = tmp_path / "walk.bvh"
    walk.write_text(walker(**WALK)[0])
    res = run_cli("motion", str(walk), "--style", "walk", "--style", "run", "--frames", "10")
    assert res.returncode == 2 and "--style given 2" in res.stderr
    p = write_path(tmp_path, {"points": [[0, 0], [0, 300]], "styles": [[0, "walk"]]})
    res = run_cli("motion", str(walk), "--frames", "10", "--path", p, "--method", "matching")
    assert res.returncode == 2 and "--method graph" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
