"""The 3D video portrait: the front view is the frame, parallax from two views, tearing at
depth jumps, crossfades blending depth, regions' depth, the stick's orbit, and the command (its
video, its masks, a window, regions, and every way a clip without depth is refused)."""
from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

import render
from capture import ClipLibrary, Frame, Recorder, load_clip
from capture.depth_frames import read_depth
from depth_clip import generate_depth_clip
from helpers import ROOT, run_cli
from installation.depth.composite import blend_depth, composite_depth
from installation.depth.orbit import Orbit, parse_view
from render.portrait_mesh import PortraitRenderer, orbit_matrix

SIZE = (240, 180)
RED, BLUE, YELLOW = (0, 0, 255), (255, 0, 0), (0, 255, 255)


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """A library clip with depth: the capture fixture, 40 frames at 240x180."""
    return generate_depth_clip(tmp_path_factory.mktemp("portrait"), frames=40, size=SIZE,
                               seed=5)


@pytest.fixture(scope="module")
def gl():
    with render.create_context(headless=True, size=SIZE) as context:
        yield context


def truth(folder, index: int) -> np.ndarray:
    return cv2.imread(str(folder / "truth" / f"{index:06d}.png"), cv2.IMREAD_GRAYSCALE) > 127


def coded(folder, index: int, stripe: bool = True) -> np.ndarray:
    """The frame's picture painted flat: the subject red, the wall blue, with a yellow stripe
    on the wall far right of the subject (something to measure the wall's shift by)."""
    image = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
    image[:] = BLUE
    if stripe:
        image[: SIZE[1] // 2, int(0.86 * SIZE[0]):int(0.9 * SIZE[0])] = YELLOW
    image[truth(folder, index)] = RED
    return image


def centroid_x(image: np.ndarray, colour) -> float:
    near = np.abs(image.astype(int) - np.array(colour)).max(axis=2) < 60
    assert near.sum() > 20, f"colour {colour} is not in the picture"
    return float(np.nonzero(near)[1].mean())


def test_front_view_is_the_frame(clip, gl):
    frame = load_clip(str(clip / "video.avi")).frames[3]
    with PortraitRenderer(gl, SIZE, SIZE) as portrait:
        portrait.draw(frame, read_depth(clip, 3))
        image = portrait.read()
    diff = np.abs(image.astype(int) - frame).max(axis=2)
    inner = diff[2:-2, 2:-2]  # the mesh runs from pixel centre to pixel centre
    # what differs is stereo's holes, which show the wall colour they were filled from
    assert inner.mean() < 3 and (inner > 24).mean() < 0.02, (inner.mean(), (inner > 24).mean())


def test_viewports_are_their_slices_of_the_canvas_portrait(clip, gl):
    """Over two projectors each portrait draws its part of the wall's canvas: the left and
    right viewports of a 480x180 canvas are the halves of the portrait fitted into the whole
    canvas (before, each fitted the whole picture into its own half)."""
    frame, depth = load_clip(str(clip / "video.avi")).frames[3], read_depth(clip, 3)
    canvas = (2 * SIZE[0], SIZE[1])
    pictures = []
    for viewport in (None, (0, 0, *SIZE), (SIZE[0], 0, *SIZE)):
        with PortraitRenderer(gl, SIZE, canvas, viewport=viewport) as portrait:
            portrait.draw(frame, depth, view=(12, 0))
            pictures.append(portrait.read().astype(int))
    whole, left, right = pictures
    assert whole.shape[:2] == (SIZE[1], canvas[0]) and left.shape[:2] == (SIZE[1], SIZE[0])
    assert np.abs(left - whole[:, :SIZE[0]]).max() <= 1
    assert np.abs(right - whole[:, SIZE[0]:]).max() <= 1
    assert np.abs(left - right).mean() > 10  # the halves differ: the test sees the slicing


def project(point_mm, pivot: float, view, focal: float) -> float:
    """The image x of a camera-space point (x right, y down, z forward, mm) seen from ``view``:
    the pinhole the portrait claims, written out independently of the shaders."""
    p = np.asarray(point_mm, float) - [0, 0, pivot]
    q = orbit_matrix(*view) @ p + [0, 0, pivot]
    return focal * q[0] / q[2] + SIZE[0] / 2


def test_parallax_near_subject_moves_against_far_wall(clip, gl):
    """From -12 and +12 degrees the wall (3 m) moves against the subject (1.2 m) by what the
    pinhole says, the way the camera moved; the subject, where the camera pivots, barely."""
    depth = read_depth(clip, 0)
    with PortraitRenderer(gl, SIZE, SIZE) as portrait:
        images = {}
        for yaw in (-12, 12):
            portrait.draw(coded(clip, 0), depth, view=(yaw, 0))
            images[yaw] = portrait.read()
        pivot, focal = portrait.pivot_mm, portrait.focal[0]
    wall_shift = centroid_x(images[12], YELLOW) - centroid_x(images[-12], YELLOW)
    subject_shift = centroid_x(images[12], RED) - centroid_x(images[-12], RED)
    stripe = np.nonzero(coded(clip, 0)[:, :, 1] == 255)
    x, y = stripe[1].mean() + 0.5, stripe[0].mean() + 0.5
    z = float(np.median(depth[stripe][depth[stripe] > 0]))
    point = [(x - SIZE[0] / 2) * z / focal, (y - SIZE[1] / 2) * z / focal, z]
    expected = project(point, pivot, (12, 0), focal) - project(point, pivot, (-12, 0), focal)
    assert expected > 10  # the camera moved right: the wall behind the pivot moves right
    assert abs(wall_shift - expected) < 0.2 * expected + 1, (wall_shift, expected)
    assert abs(subject_shift) < 0.3 * wall_shift, (subject_shift, wall_shift)


def red_area(image: np.ndarray) -> int:
    return int((np.abs(image.astype(int) - RED).max(axis=2) < 60).sum())


def test_torn_at_the_subject_edge_not_stretched(clip, gl):
    """From an oblique view the wall shows beside the subject's edge: the subject keeps its
    own area instead of growing a band stretched from its edge to the wall (which the untorn
    mesh does draw), and the wall is there, right beside it."""
    depth, picture = read_depth(clip, 0), coded(clip, 0, stripe=False)
    areas, images = {}, {}
    for tear, view in ((0.08, (0, 0)), (0.08, (20, 0)), (1e9, (20, 0))):
        with PortraitRenderer(gl, SIZE, SIZE, tear=tear) as portrait:
            portrait.draw(picture, depth, view=view)
            images[tear, view] = portrait.read()
        areas[tear, view] = red_area(images[tear, view])
    front = areas[0.08, (0, 0)]
    assert abs(front - truth(clip, 0).sum()) < 0.02 * front  # the front view: the subject
    assert areas[1e9, (20, 0)] > 1.2 * front, areas  # the rubber sheet, found untorn
    assert abs(areas[0.08, (20, 0)] - front) < 0.06 * front, areas
    # every row through the chest, right of the subject: the wall
    torn = images[0.08, (20, 0)]
    for y in range(int(0.6 * SIZE[1]), int(0.85 * SIZE[1]), 4):
        row = torn[y]
        red = np.nonzero(np.abs(row.astype(int) - RED).max(axis=1) < 60)[0]
        beside = row[red.max() + 2:red.max() + 12]  # past the edge pixel, filtered
        assert (np.abs(beside.astype(int) - BLUE).max(axis=1) < 80).all(), (y, beside)


def test_crossfade_blends_depth(gl):
    """A wall at 1 m fading into a wall at 3 m, half way, stands where a wall at 2 m does."""
    w, h = SIZE
    picture = np.zeros((h, w, 3), np.uint8)
    picture[:] = BLUE
    picture[:, int(0.8 * w):int(0.85 * w)] = YELLOW

    def wall(mm: int) -> np.ndarray:
        return np.full((h, w), mm, np.uint16)

    with PortraitRenderer(gl, SIZE, SIZE, pivot_mm=1000.0) as portrait:
        def x(*args, **kw) -> float:
            portrait.draw(*args, view=(15, 0), **kw)
            return centroid_x(portrait.read(), YELLOW)
        near, far, middle = x(picture, wall(1000)), x(picture, wall(3000)), x(picture, wall(2000))
        blend = x(picture, wall(1000), picture, wall(3000), weight=0.5)
    assert abs(far - near) > 8, (near, far)
    assert abs(blend - middle) < 1.0, (blend, middle, near, far)


def test_renderer_refuses_bad_input(gl):
    with PortraitRenderer(gl, SIZE, SIZE) as portrait:
        frame = np.zeros((SIZE[1], SIZE[0], 3), np.uint8)
        with pytest.raises(ValueError, match="uint16 millimetres"):
            portrait.draw(frame, np.zeros((SIZE[1], SIZE[0]), np.float32))
        with pytest.raises(ValueError, match="uint16 millimetres"):
            portrait.draw(frame, np.zeros((10, 10), np.uint16))
        with pytest.raises(ValueError, match="BGR uint8"):
            portrait.draw(frame[:10], np.zeros((SIZE[1], SIZE[0]), np.uint16))
        with pytest.raises(ValueError, match="weight"):
            portrait.draw(frame, np.zeros((SIZE[1], SIZE[0]), np.uint16), weight=1.5)
        with pytest.raises(ValueError, match="frame b's depth"):
            portrait.draw(frame, np.zeros((SIZE[1], SIZE[0]), np.uint16), frame, weight=0.5)


def test_stick_orbits_and_drifts_back():
    orbit = Orbit(fps=30, rest=(5.0, 0.0))
    for _ in range(60):  # two seconds held full right and up
        view = orbit.step((1.0, -1.0))
    assert view[0] == pytest.approx(5.0 + 25.0, abs=0.1) and view[1] == pytest.approx(15, abs=0.1)
    released = [orbit.step(None) for _ in range(60)]
    assert released[0][0] < view[0] and released[-1] == pytest.approx((5.0, 0.0), abs=0.1)
    assert all(a[0] >= b[0] for a, b in zip(released, released[1:]))  # no overshoot
    assert parse_view("12,-5") == (12.0, -5.0)
    for bad in ("12", "a,b", "90,0", "0,60", "nan,0"):
        with pytest.raises(ValueError, match="--view"):
            parse_view(bad)


def frame_count(path) -> int:
    cap = cv2.VideoCapture(str(path))
    try:
        return int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()


def test_cli_writes_the_portrait_and_the_masks(clip, tmp_path):
    out, masks = tmp_path / "portrait.avi", tmp_path / "masks"
    done = run_cli("portrait", str(clip), "--frames", "12", "--view", "10,4", "--out", str(out),
                   "--masks-out", str(masks))
    assert done.returncode == 0, done.stderr
    assert frame_count(out) == 12
    names = sorted(p.name for p in masks.iterdir())
    assert names == [f"{i:06d}.png" for i in range(40)]  # one per source frame
    scores = []
    for i, name in enumerate(names):
        m = cv2.imread(str(masks / name), cv2.IMREAD_UNCHANGED)
        assert m.dtype == np.uint8 and set(np.unique(m)) <= {0, 255}
        t = truth(clip, i)
        scores.append(((m > 0) & t).sum() / ((m > 0) | t).sum())
    assert np.mean(scores) >= 0.95 and min(scores) >= 0.85, scores


def test_cli_steered_by_a_controller_recording(clip, tmp_path):
    """The recorded stick (pushed right from 0.52 s) swings the view: the frames differ from
    the front view's, and the run is the same twice (the frame count is its clock)."""
    recording = ROOT / "fixtures" / "controllers" / "ds4_right_left.jsonl"
    runs = []
    for name, extra in (("still", []), ("a", ["--controller", f"replay:{recording}"]),
                        ("b", ["--controller", f"replay:{recording}"])):
        out = tmp_path / f"{name}.avi"
        done = run_cli("portrait", str(clip), "--frames", "24", "--out", str(out), *extra)
        assert done.returncode == 0, done.stderr
        cap = cv2.VideoCapture(str(out))
        runs.append(np.stack([cap.read()[1] for _ in range(24)]).astype(int))
        cap.release()
    still, a, b = runs
    assert np.array_equal(a, b)
    assert np.array_equal(a[:12], still[:12])  # the stick at rest until 0.52 s
    assert np.abs(a[-4:] - still[-4:]).mean() > 4


def no_depth_clip(root) -> str:
    """A library clip recorded without depth (what a V4L2 camera records)."""
    frames = load_clip(str(ROOT / "fixtures" / "clips" / "pendulum.avi")).frames[:10]
    recorder = Recorder(ClipLibrary(str(root), recover=False))
    recorder.start("flat", fps=30.0, size=(frames.shape[2], frames.shape[1]), source="test")
    for i, image in enumerate(frames):
        recorder.write(Frame(i, i / 30.0, image))
    return recorder.finish().folder


@pytest.mark.parametrize("extra", [["--out", "X.avi"], ["--out", "X.avi", "--masks-out", "M"],
                                   ["--out", "X.avi", "--view", "5,5"]])
def test_cli_refuses_a_clip_without_depth(tmp_path, extra):
    extra = [str(tmp_path / e) if e in ("X.avi", "M") else e for e in extra]
    for clip in (no_depth_clip(tmp_path / "library"),
                 str(ROOT / "fixtures" / "clips" / "pendulum.avi")):
        done = run_cli("portrait", clip, *extra)
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and "has no depth" in lines[0] and "OAK camera" in lines[0], \
            done.stderr
        assert "Traceback" not in done.stderr
        assert not (tmp_path / "X.avi").exists() and not (tmp_path / "M").exists()
        shutil.rmtree(tmp_path / "library", ignore_errors=True)


def test_cli_refuses_depth_that_ends_early(clip, tmp_path):
    """A clip whose depth stops before its video (copied, a depth file removed)."""
    copy = tmp_path / "short"
    shutil.copytree(clip, copy)
    (copy / "depth" / "000039.png").unlink()
    done = run_cli("portrait", str(copy), "--out", str(tmp_path / "x.avi"))
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and "40" in lines[0] and "39" in lines[0], \
        done.stderr


@pytest.mark.parametrize("damage, message", [
    (lambda path: path.write_bytes(b""), "000005.png: not a readable PNG (torn or corrupt)"),
    (lambda path: cv2.imwrite(str(path), cv2.resize(cv2.imread(str(path), -1), (40, 30))),
     f"000005.png: a depth frame of 40x30 under a {SIZE[0]}x{SIZE[1]} video"),
])
def test_cli_refuses_a_damaged_depth_frame(clip, tmp_path, damage, message):
    """A depth frame emptied (a zero-byte file was an OpenCV assertion's traceback) or of
    another size than the video (an IndexError's) is one line naming the file."""
    copy = tmp_path / "damaged"
    shutil.copytree(clip, copy)
    damage(copy / "depth" / "000005.png")
    done = run_cli("portrait", str(copy), "--frames", "3", "--out", str(tmp_path / "x.avi"))
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and message in lines[0], done.stderr
    assert not (tmp_path / "x.avi").exists()


@pytest.mark.parametrize("args, message", [
    (["--out", "x.mov"], "no video codec"),
    (["--view", "100,0", "--out", "x.avi"], "--view"),
    (["--depth-range", "3000:1000", "--out", "x.avi"], "--depth-range"),
    (["--monitor", "1"], "--fullscreen"),
    (["--mesh-step", "1000", "--out", "x.avi"], "mesh-step"),
])
def test_cli_refuses_bad_options(clip, tmp_path, args, message):
    args = [str(tmp_path / a) if a.startswith("x.") else a for a in args]
    done = run_cli("portrait", str(clip), *args)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr


def test_cli_without_display_or_out(clip, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    done = run_cli("portrait", str(clip))
    assert done.returncode == 2 and "--out VIDEO" in done.stderr, done.stderr



def test_cli_window(clip, display):
    """In a window (a private X server), for the frames asked for."""
    done = run_cli("portrait", str(clip), "--frames", "6", "--view=-8,0")
    assert done.returncode == 0, done.stderr
    assert "portrait: 6 frames" in done.stderr


def test_region_depth_composites_as_the_colour_does():
    """Each region's depth over the ones before it through its hard mask; a crossfade blends
    depths where both frames measured, and leaves a hole where either did not."""
    depths = {0: np.full((4, 6), 1000, np.uint16), 1: np.full((4, 6), 3000, np.uint16),
              2: np.full((4, 6), 2000, np.uint16)}
    depths[2][0, 0] = 0
    right = np.zeros((4, 6), np.float32)
    right[:, 3:] = 0.8
    right[:, 2] = 0.3  # a feathered edge: under a half, not the region's
    out = composite_depth([(np.ones((4, 6)), 0, None, 0.0), (right, 1, 2, 0.25)],
                          depths.__getitem__)
    assert (out[:, :3] == 1000).all() and (out[:, 3:] == 2750).all()
    assert blend_depth(depths[2], depths[1], 0.5)[0, 0] == 0
    assert blend_depth(depths[2], depths[1], 0.5)[1, 1] == 2500


def test_cli_with_regions(clip, tmp_path):
    """--regions as synth takes them: the left part of the picture loops on its own."""
    regions = tmp_path / "left.json"
    regions.write_text('{"regions": [{"polygon": [[0, 0], [120, 0], [120, 180], [0, 180]]}]}')
    out = tmp_path / "regions.avi"
    done = run_cli("portrait", str(clip), "--frames", "8", "--regions", str(regions),
                   "--out", str(out), "--view", "6,0")
    assert done.returncode == 0, done.stderr
    assert frame_count(out) == 8


def test_cli_unwritable_out(clip, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    done = run_cli("portrait", str(clip), "--frames", "2", "--out", str(blocker / "x.avi"))
    assert done.returncode == 2 and f"its folder {blocker} is not a folder" in done.stderr, \
        done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
