"""The depth matte: IoU against the true matte on clips with stereo holes at the edges (the
capture fixture at several seeds and sizes, and scenes of other shapes, depths and hole widths
made here), the given range, the temporal vote, bad input, and the mask files it writes."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from capture import load_clip
from capture.depth_frames import depth_count, read_depth
from depth_clip import generate_depth_clip
from installation.depth.box import parse_depth_range, subject_range
from installation.depth.matte import depth_mattes, temporal_vote
from installation.regions.mask_files import regions_from_config, write_masks


def iou(matte: np.ndarray, truth: np.ndarray) -> float:
    a, b = matte > 0, truth > 0
    return float((a & b).sum() / max(1, (a | b).sum()))


def assert_acceptable(mattes, truths, what: str) -> None:
    scores = np.array([iou(m, t) for m, t in zip(mattes, truths)])
    assert scores.mean() >= 0.95 and scores.min() >= 0.85, \
        f"{what}: mean IoU {scores.mean():.4f}, worst {scores.min():.4f} (frame {scores.argmin()})"


@pytest.mark.parametrize("seed, size", [(0, (160, 120)), (3, (256, 144)), (7, (200, 200))])
def test_fixture_clip_matte(tmp_path, seed, size):
    """The recorded clip as the library stores it: MJPEG colour, PNG depth with edge holes."""
    folder = generate_depth_clip(tmp_path, frames=12, size=size, seed=seed)
    clip = load_clip(str(folder / "video.avi"))
    n = depth_count(folder)
    assert n == len(clip.frames)
    depths = [read_depth(folder, i) for i in range(n)]
    truths = [cv2.imread(str(folder / "truth" / f"{i:06d}.png"), cv2.IMREAD_GRAYSCALE)
              for i in range(n)]
    mattes = depth_mattes(clip.frames, depths)
    assert_acceptable(mattes, truths, f"seed {seed} {size}")
    again = depth_mattes(clip.frames, depths)  # the same frames, the same matte
    assert all(np.array_equal(a, b) for a, b in zip(mattes, again))


def _texture(rng, h, w, tint, blur):
    noise = cv2.GaussianBlur(rng.random((h, w, 3), np.float32), (0, 0), blur)
    noise = (noise - noise.min()) / max(1e-6, float(noise.max() - noise.min()))
    return np.clip(0.55 * np.asarray(tint, np.float32) + 115 * noise, 0, 255).astype(np.uint8)


def _silhouette(shape: str, w: int, h: int, cx: float, cy: float, s: float) -> np.ndarray:
    m = np.zeros((h, w), np.uint8)
    if shape == "figure":  # head, neck, shoulders down to the bottom edge
        cv2.ellipse(m, (int(cx), int(cy - 0.55 * s)), (int(0.16 * s), int(0.21 * s)), 0, 0, 360,
                    1, -1)
        cv2.rectangle(m, (int(cx - 0.08 * s), int(cy - 0.4 * s)),
                      (int(cx + 0.08 * s), int(cy - 0.25 * s)), 1, -1)
        cv2.rectangle(m, (int(cx - 0.33 * s), int(cy - 0.3 * s)), (int(cx + 0.33 * s), h), 1, -1)
    elif shape == "ellipse":  # a tilted egg floating free
        cv2.ellipse(m, (int(cx), int(cy)), (int(0.35 * s), int(0.5 * s)), 15, 0, 360, 1, -1)
    else:  # a star: concave corners, thin points
        angles = np.linspace(0, 2 * np.pi, 9, endpoint=False)
        r = s * np.array([0.5, 0.3, 0.45, 0.28, 0.5, 0.33, 0.42, 0.3, 0.47])
        points = np.stack([cx + r * np.cos(angles), cy + r * np.sin(angles)], 1)
        cv2.fillPoly(m, [points.astype(np.int32)], 1)
    return m.astype(bool)


def variant_scene(seed: int, size: tuple[int, int], shape: str, near: float, far: float,
                  hole: int, frames: int = 5, scale: float = 0.7):
    """A subject of ``shape`` (``scale`` of the picture's height), at ``near`` mm, relief 8 cm,
    moving sideways, over a slanted textured wall at ``far`` mm; stereo's holes: the
    ``hole``-pixel strip left of the subject (80% of it), half of the edge pixels, speckles.
    Colours: two random tints at least 50 levels apart, noise, JPEG at quality 75."""
    rng = np.random.default_rng(seed)
    w, h = size
    tint_bg = rng.uniform(30, 220, 3)
    tint_fg = rng.uniform(30, 220, 3)
    while np.linalg.norm(tint_fg - tint_bg) < 50:
        tint_fg = rng.uniform(30, 220, 3)
    background = _texture(rng, h, w, tint_bg, 2.0 * w / 320)
    skin = _texture(rng, h, w, tint_fg, 1.5 * w / 320)
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float32)
    wall = far * (1 + 0.1 * (cols / w - 0.5))
    colours, depths, truths = [], [], []
    for t in range(frames):
        cx, cy = w * (0.5 + 0.08 * np.sin(0.7 * t + seed)), 0.55 * h
        inside = _silhouette(shape, w, h, cx, cy, scale * h)
        colour = background.copy()
        colour[inside] = np.roll(skin, int(cx - w / 2), axis=1)[inside]
        colour = np.clip(colour + rng.normal(0, 3, colour.shape), 0, 255).astype(np.uint8)
        colour = cv2.imdecode(cv2.imencode(".jpg", colour, [cv2.IMWRITE_JPEG_QUALITY, 75])[1],
                              cv2.IMREAD_COLOR)  # what the library's MJPEG does to edges
        relief = 80 * np.exp(-((cols - cx) ** 2 + (rows - cy) ** 2) / (2 * (0.3 * h) ** 2))
        depth = np.where(inside, near - relief, wall) * (1 + rng.normal(0, 0.005, (h, w)))
        strip = np.zeros_like(inside)
        for k in range(1, hole + 1):
            strip |= np.roll(inside, -k, axis=1) & ~inside
        edge = cv2.morphologyEx(inside.astype(np.uint8), cv2.MORPH_GRADIENT,
                                np.ones((3, 3), np.uint8)) > 0
        speckle = cv2.dilate((rng.random((h, w)) < 0.002).astype(np.uint8),
                             np.ones((5, 5), np.uint8)) > 0
        holes = (strip & (rng.random((h, w)) < 0.8)) | (edge & (rng.random((h, w)) < 0.5))
        depth[holes | speckle] = 0
        colours.append(colour)
        depths.append(np.clip(depth, 0, 65535).astype(np.uint16))
        truths.append(inside)
    return colours, depths, truths


@pytest.mark.parametrize("seed, size, shape, near, far, hole, scale", [
    (11, (320, 240), "figure", 1200, 3000, 8, 0.7),
    (12, (200, 150), "ellipse", 900, 2500, 5, 0.7),
    (13, (400, 224), "star", 1600, 4200, 14, 0.9),
    (14, (240, 240), "figure", 700, 1600, 18, 1.1),
    (15, (320, 240), "ellipse", 1500, 3500, 6, 0.15),  # under 1% of the picture
])
def test_variant_scenes(seed, size, shape, near, far, hole, scale):
    colours, depths, truths = variant_scene(seed, size, shape, near, far, hole, scale=scale)
    assert_acceptable(depth_mattes(colours, depths), truths, f"{shape} {size} hole {hole}")


def test_automatic_box_is_the_nearest_body():
    """A small near speck does not win; the body and the wall are told apart."""
    _, depths, truths = variant_scene(21, (200, 150), "ellipse", 1000, 3000, 4, frames=1)
    depth = depths[0].copy()
    depth[:3, :3] = 400  # nine pixels of noise much nearer than the subject
    near, far = subject_range(depth)
    assert 800 <= near <= 1000 and 1000 <= far <= 1300, (near, far)
    assert subject_range(np.zeros((50, 60), np.uint16)) is None


def test_given_range_picks_what_lies_in_it():
    colours, depths, truths = variant_scene(22, (200, 150), "ellipse", 1000, 3000, 4, frames=3)
    subject = depth_mattes(colours, depths, depth_range=(800, 1200))
    assert min(iou(m, t) for m, t in zip(subject, truths)) >= 0.9
    wall = depth_mattes(colours, depths, depth_range=(2500, 3500))
    assert min(iou(m, ~t) for m, t in zip(wall, truths)) >= 0.9  # the wall is the body there
    nothing = depth_mattes(colours, depths, depth_range=(5000, 6000))
    assert all(not m.any() for m in nothing)


def test_no_depth_measured_is_an_empty_matte():
    colours = [np.full((40, 50, 3), 128, np.uint8)] * 3
    mattes = depth_mattes(colours, [np.zeros((40, 50), np.uint16)] * 3)
    assert len(mattes) == 3 and all(m.dtype == np.uint8 and not m.any() for m in mattes)


def test_vote_removes_flicker_and_keeps_motion():
    still = [np.full((20, 20, 3), 90, np.uint8)] * 3
    flicker = [np.zeros((20, 20), np.uint8) for _ in range(3)]
    flicker[1][5:10, 5:10] = 255  # one frame says subject where the picture never changed
    assert not temporal_vote(flicker, still)[1].any()
    moving = [np.zeros((20, 20, 3), np.uint8) for _ in range(3)]
    edges = [np.zeros((20, 20), np.uint8) for _ in range(3)]
    for t in range(3):  # a bright bar that jumps 6 pixels a frame, and its matte
        moving[t][:, 6 * t:6 * t + 4] = 255
        edges[t][:, 6 * t:6 * t + 4] = 255
    assert np.array_equal(temporal_vote(edges, moving)[1], edges[1])


def test_bad_input_says_what_is_wrong():
    colour = np.zeros((30, 40, 3), np.uint8)
    with pytest.raises(ValueError, match="2 colour frames but 1 depth"):
        depth_mattes([colour, colour], [np.zeros((30, 40), np.uint16)])
    with pytest.raises(ValueError, match="uint16 mm at the colour frame's size"):
        depth_mattes([colour], [np.zeros((30, 41), np.uint16)])
    with pytest.raises(ValueError, match="uint16 mm"):
        depth_mattes([colour], [np.zeros((30, 40), np.float32)])
    with pytest.raises(ValueError, match="BGR uint8"):
        depth_mattes([colour[..., 0]], [np.zeros((30, 40), np.uint16)])


@pytest.mark.parametrize("text", ["1000", "a:b", "2000:1000", "0:100", "10:70000"])
def test_depth_range_refused(text):
    with pytest.raises(ValueError, match="--depth-range"):
        parse_depth_range(text)
    assert parse_depth_range("500:2000") == (500, 2000)


def test_mask_files_round_trip(tmp_path):
    masks = [np.zeros((30, 40), np.uint8) for _ in range(3)]
    for i, m in enumerate(masks):
        m[5:15, 10 * i:10 * i + 8] = 255
    assert write_masks(tmp_path / "masks", masks) == 3
    names = sorted(p.name for p in (tmp_path / "masks").iterdir())
    assert names == ["000000.png", "000001.png", "000002.png"]
    back = regions_from_config(",".join(str(tmp_path / "masks" / n) for n in names), (40, 30))
    assert all(np.array_equal(r.mask, m > 0) for r, m in zip(back, masks))
    assert cv2.imread(str(tmp_path / "masks" / "000001.png"), cv2.IMREAD_UNCHANGED).dtype == \
        np.uint8


def test_mask_write_failure_leaves_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OSError, match="cannot write it .its folder .* is not a folder"):
        write_masks(blocker / "masks", [np.zeros((4, 4), np.uint8)])
