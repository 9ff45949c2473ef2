"""BVH reading, writing and forward kinematics against known geometry."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from helpers import ROOT
from installation.motion.bvh import BvhError, format_bvh, joint_positions, parse_bvh, read_bvh
from installation.motion.rotations import (
    euler_to_matrix,
    matrix_to_euler,
    matrix_to_quat,
    quat_to_matrix,
    slerp_matrices,
)
from mocap.walker import walker

MOCAP = ROOT / "fixtures" / "mocap"


def test_mocapbank_reads_and_round_trips():
    m = read_bvh(MOCAP / "mocapbank.bvh")
    assert m.frames == 455 and m.fps == pytest.approx(30, rel=1e-4)
    assert m.skeleton.joints[0].channels[:3] == ["Xposition", "Yposition", "Zposition"]
    assert m.skeleton.joints[0].rotation_order == "ZXY"
    again = parse_bvh(format_bvh(m))
    assert [j.name for j in again.skeleton.joints] == [j.name for j in m.skeleton.joints]
    assert np.abs(again.channels - m.channels).max() < 1e-6
    assert np.abs(joint_positions(again) - joint_positions(m)).max() < 1e-4


def test_sinusoidal_chain_geometry():
    """base at its position channels; child1 5 up; child2 5 to -x (an X rotation leaves it);
    child3 3 up, turned about X by child1's angle."""
    m = read_bvh(MOCAP / "sinusoidal.bvh")
    p = joint_positions(m)
    base = m.channels[:, :3]
    angle = np.radians(m.channels[:, 9] + m.channels[:, 12])  # child1 and child2 Xrotation
    assert np.allclose(p[:, 0], base)
    assert np.allclose(p[:, 1], base + [0, 5, 0])
    assert np.allclose(p[:, 2], base + [-5, 5, 0])
    expect = base + np.column_stack([np.full_like(angle, -5), 5 + 3 * np.cos(angle),
                                     3 * np.sin(angle)])
    assert np.allclose(p[:, 3], expect)
    assert np.ptp(angle) > 0.5  # the chain really swings (45 degrees)


def test_walker_root_path_and_rest_pose():
    text, path = walker()
    m = parse_bvh(text)
    p = joint_positions(m)
    assert np.abs(p[:, 0, [0, 2]] - path).max() < 1e-5
    m.channels[:] = 0
    rest = joint_positions(m)
    names = [j.name for j in m.skeleton.joints]
    # head end: hips offset + spine + head + end site, straight up
    assert np.allclose(rest[0, names.index("Head_end")], [0, 90 + 12 + 45 + 15, 0])
    assert np.allclose(rest[0, names.index("LeftFoot_end")], [10, 90 - 5 - 42 - 40 - 3, 15])


@pytest.mark.parametrize("order", ["".join(p) for p in itertools.permutations("XYZ")])
def test_euler_round_trip_every_order(order):
    rng = np.random.default_rng(0)
    a = rng.uniform(-170, 170, (200, 3))
    a[:, 1] = rng.uniform(-85, 85, 200)
    m = euler_to_matrix(a, order)
    assert np.abs(matrix_to_euler(m, order) - a).max() < 1e-9
    assert np.abs(quat_to_matrix(matrix_to_quat(m)) - m).max() < 1e-12
    # an independent check of the convention: the first axis is applied last to a vector
    single = np.zeros((1, 3))
    single[0, 0] = 90
    v = np.zeros(3)
    v["XYZ".index(order[1])] = 1
    rotated = euler_to_matrix(single, order)[0] @ v
    assert np.allclose(np.cross(np.eye(3)["XYZ".index(order[0])], v), rotated)


def test_slerp_halfway_and_ends():
    a = euler_to_matrix(np.array([[10.0, 0, 0]]), "XYZ")
    b = euler_to_matrix(np.array([[70.0, 0, 0]]), "XYZ")
    assert np.allclose(slerp_matrices(a, b, 0.0), a)
    assert np.allclose(slerp_matrices(a, b, 1.0), b)
    assert np.allclose(matrix_to_euler(slerp_matrices(a, b, 0.5), "XYZ"), [[40, 0, 0]])


GOOD = (MOCAP / "sinusoidal.bvh").read_text()


@pytest.mark.parametrize("text, needle", [
    (GOOD.split("MOTION")[0], "no MOTION"),
    (GOOD.replace("-3.0 6.0 5.0 0.0 0.0 0.0 0.0 0.0 0.0 -90.0 0.0 0.0 0.0 0.0 0.0",
                  "-3.0 6.0 5.0 0.0 0.0 0.0 0.0 0.0 -90.0 0.0 0.0 0.0 0.0 0.0", 1),
     "14 values where the hierarchy declares 15"),
    (GOOD.replace("-3.0 6.0 5.0 0.0 0.0 0.0 0.0 0.0 0.0 -90.0", "-3.0 six 5.0 0.0 0.0 0.0 0.0 "
                  "0.0 0.0 -90.0", 1), "'six' is not a number"),
    (GOOD.replace("Frames: 120", "Frames: 121"), "says 121 frames but 120"),
    (GOOD.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 3 Xrotation Yrot Z", 1),
     "unknown channel"),
    (GOOD.replace("OFFSET 0.0 5.0 0.0", "OFFSET 0.0 nan 0.0"), "not a finite number"),
    ("not a bvh at all", "expected 'HIERARCHY'"),
    ("", "the file ends"),
])
def test_malformed_files_are_named_errors(text, needle):
    with pytest.raises(BvhError, match=needle.replace("(", r"\(")):
        parse_bvh(text, "x.bvh")


@pytest.mark.parametrize("source", ["mocapbank", "sinusoidal", "walker", "written"])
def test_the_reader_agrees_with_an_independent_one(source, tmp_path):
    """bvh-python (a test-only dependency) parses the same hierarchy, offsets, channels,
    frame time and every channel value, also of a file our writer produced."""
    from bvh import Bvh
    if source == "walker":
        text = walker()[0]
    elif source == "written":
        text = format_bvh(read_bvh(MOCAP / "mocapbank.bvh"))
    else:
        text = (MOCAP / f"{source}.bvh").read_text()
    # bvh-python loses a last frame line that has no newline after it (sinusoidal.bvh's)
    ours, theirs = parse_bvh(text), Bvh(text if text.endswith("\n") else text + "\n")
    joints = [j for j in ours.skeleton.joints if not j.end_site]
    assert [j.name for j in joints] == theirs.get_joints_names()
    assert ours.frames == theirs.nframes
    assert ours.frame_time == pytest.approx(theirs.frame_time, rel=1e-6)
    column = 0
    for j in joints:
        assert j.channels == theirs.joint_channels(j.name)
        assert np.allclose(j.offset, theirs.joint_offset(j.name))
        parent = theirs.joint_parent(j.name)
        assert (parent.name if parent else None) == \
            (ours.skeleton.joints[j.parent].name if j.parent >= 0 else None)
        values = np.array(theirs.frames_joint_channels(j.name, j.channels), np.float64)
        width = len(j.channels)
        assert np.allclose(ours.channels[:, column:column + width], values.reshape(-1, width),
                           atol=1e-6)
        column += width
    assert column == ours.channels.shape[1]
