"""The gallery's sprite pond: a visitor's recording becomes a sprite that swims over the
picture, the newest steered by the controller; capacity and retention make the oldest leave; a
clip without a sprite stays a texture clip only."""
from __future__ import annotations

import logging
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

import render
from capture import ClipInfo, ClipLibrary
from capture.partial import VIDEO
from installation.runtime.config import ConfigError, SpritesSection, parse_config
from installation.runtime.gallery import Gallery
from installation.runtime.parts.sprite_pond import PondLayer
from runtime_helpers import controller_recording, gallery_config
from sprite_clip import FPS, SpriteClipSpec, write_sprite_clip

SPEC = SpriteClipSpec(size=(240, 180), frames=150, body=(20, 7), speed=1.5, seed=3)
CANVAS = (480, 360)


def fish_clip(folder: Path, seed: int, frames: int = 120) -> ClipInfo:
    """A fish clip laid out as a library clip (its video in the folder), as the camera part
    hands a finished recording over."""
    spec = SpriteClipSpec(size=SPEC.size, frames=frames, body=SPEC.body, speed=SPEC.speed,
                          seed=seed)
    write_sprite_clip(folder, spec).rename(folder / VIDEO)
    return clip_info(folder, frames)


def still_clip(folder: Path, frames: int = 60) -> ClipInfo:
    """Nothing moves: camera noise over a textured wall."""
    rng = np.random.default_rng(5)
    wall = rng.integers(40, 200, (SPEC.size[1], SPEC.size[0], 3)).astype(np.float32)
    folder.mkdir(parents=True)
    writer = cv2.VideoWriter(str(folder / VIDEO), cv2.VideoWriter_fourcc(*"MJPG"), FPS,
                             SPEC.size)
    for _ in range(frames):
        writer.write(np.clip(wall + rng.normal(0, 2, wall.shape), 0, 255).astype(np.uint8))
    writer.release()
    return clip_info(folder, frames)


def clip_info(folder: Path, frames: int) -> ClipInfo:
    return ClipInfo(name=folder.name, folder=str(folder), source="test", width=SPEC.size[0],
                    height=SPEC.size[1], fps=FPS, frames=frames, timestamps=(), created="",
                    recovered=False, size_bytes=0)


class Board:
    def __init__(self):
        self.info = {}

    def set_info(self, **info):
        self.info.update(info)


@contextmanager
def pond_over_texture(context, cfg: SpritesSection, tmp_path: Path, seed: int):
    """(picture, texture): the pond's picture after one step with one fish clip, drawn over a
    flat texture of seeded random colours, while the pond and its renderer are open."""
    texture = cv2.resize(np.random.default_rng(seed).integers(0, 255, (9, 12, 3)).astype(
        np.uint8), CANVAS)
    info = fish_clip(tmp_path / "fish", seed=21, frames=90)
    with (PondLayer(cfg, CANVAS).start(context, SPEC.size[0]) as pond,
          render.Renderer(context, CANVAS, CANVAS, frame_provider=lambda c, i: texture) as flat):
        pond.recorded(info)
        pond.part.step()
        flat.draw([render.RegionLayer(0, ("other", 0), None, 0.0, "cut")])
        picture = pond.frame(flat, (1.0, 0.0), SimpleNamespace(clip_id="other"))
        assert picture is pond.canvas
        yield picture, texture


def test_every_output_takes_the_pond_picture(tmp_path, display):
    """A window presents the pond's picture the right way up (on a private X server); PNG
    and video files get exactly what it holds. First in the module: a window cannot open
    while the headless context of the tests below is current."""
    cfg = SpritesSection(enabled=True, capacity=1, directions=8)
    with render.create_context(headless=False, fullscreen=False, size=CANVAS,
                               vsync=False) as context:
        with pond_over_texture(context, cfg, tmp_path, seed=2) as (picture, texture):
            expected = picture.read()
            render.WindowOutput(context, fps=30).write(picture)
            picture.present(context.screen())  # what the next swap would show
            screen = context.screen()
            rgb = np.frombuffer(screen.read(components=3), np.uint8).reshape(
                CANVAS[1], CANVAS[0], 3)
            with render.PngOutput(tmp_path / "png") as png:
                png.write(picture)
            with render.VideoFileOutput(tmp_path / "out.mkv", 30, CANVAS) as video:
                video.write(picture)
    assert (np.abs(expected.astype(int) - texture).max(axis=2) > 30).sum() > 200  # a fish
    assert np.abs(rgb[::-1, :, ::-1].astype(int) - expected).max() <= 1
    assert np.array_equal(cv2.imread(str(tmp_path / "png" / "frame_000000.png")), expected)
    cap = cv2.VideoCapture(str(tmp_path / "out.mkv"))
    ok, frame = cap.read()
    cap.release()
    assert ok and np.array_equal(frame, expected)


@pytest.fixture(scope="module")
def layer(gl, tmp_path_factory):  # noqa: F811
    """A pond of capacity 2 fed three fish clips and a still one through the analysis part."""
    tmp = tmp_path_factory.mktemp("pond")
    cfg = SpritesSection(enabled=True, capacity=2, directions=8)
    board = Board()
    with PondLayer(cfg, CANVAS, board=board).start(gl, width=SPEC.size[0]) as pond:
        pond.infos = [fish_clip(tmp / f"fish{k}", seed=10 + k) for k in range(3)]
        pond.still = still_clip(tmp / "still")
        pond.board = board
        yield pond


def analyse_all(layer, infos) -> None:
    """Hand the part finished recordings and let it work through them, as its thread does."""
    for info in infos:
        layer.recorded(info)
    while layer.part.step():
        pass


def test_a_clip_without_a_sprite_is_said_in_one_line_and_joins_nothing(layer, caplog):
    with caplog.at_level(logging.INFO, logger="installation.runtime.parts.sprite_pond"):
        analyse_all(layer, [layer.still])
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1 and lines[0].startswith("clip still has no sprite (no sprite found")
    assert "plays as a texture only" in lines[0]
    assert layer.part.finished() == []


def test_capacity_lets_the_oldest_leave_and_releases_its_sheet(layer):
    analyse_all(layer, layer.infos[:1])
    background = np.full((CANVAS[1], CANVAS[0], 3), 30, np.uint8)
    with render.Renderer(layer.canvas.ctx, source_size=CANVAS, output_size=CANVAS,
                         frame_provider=lambda c, i: background) as flat:
        flat.draw([render.RegionLayer(0, ("other", 0), None, 0.0, "cut")])
        picture = layer.frame(flat, None, SimpleNamespace(clip_id="other"))
        assert picture is layer.canvas
        first = layer.pond.sprites[0].sheet
        owned = len(layer.canvas._resources)  # GL objects with one sprite's sheet
        analyse_all(layer, layer.infos[1:])
        layer.frame(flat, None, SimpleNamespace(clip_id="other"))
    assert [s.clip for s in layer.clips.values()] == ["fish1", "fish2"]
    assert layer.canvas._sheets[first] is None  # the oldest's crops left the GPU
    assert len(layer.canvas._resources) == owned + 1  # two sheets: nothing else stays
    assert layer.board.info["sprites"]["count"] == 2


def test_the_sprites_swim_over_the_texture_playing_or_their_own_plate(layer):
    """Over another clip's picture the background is that picture, untouched away from the
    sprites; while a sprite's own clip plays (or nothing), it is that clip's plate."""
    rng = np.random.default_rng(1)
    texture = cv2.resize(rng.integers(0, 255, (9, 12, 3)).astype(np.uint8), CANVAS)
    with render.Renderer(layer.canvas.ctx, source_size=CANVAS, output_size=CANVAS,
                         frame_provider=lambda c, i: texture) as flat:
        flat.draw([render.RegionLayer(0, ("other", 0), None, 0.0, "cut")])
        seen = layer.frame(flat, None, SimpleNamespace(clip_id="other")).read()
        covered = sprite_cover(layer)
        own = layer.frame(flat, None, SimpleNamespace(clip_id="fish2")).read()
        own_covered = sprite_cover(layer)
    assert covered.any() and not covered.all()
    assert np.abs(seen.astype(int) - texture)[away(covered)].max() <= 2
    assert np.abs(seen.astype(int) - texture)[covered].mean() > 20  # the fish is on it
    plate = cv2.resize(layer.clips[max(layer.clips)].plate, CANVAS)
    assert np.abs(own.astype(int) - plate)[away(own_covered)].max() <= 2


def away(covered: np.ndarray) -> np.ndarray:
    """Pixels 3 or more from any sprite pixel (the crop's soft edge lies between)."""
    return ~cv2.dilate(covered.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)


def sprite_cover(layer, alpha: int = 0) -> np.ndarray:
    """Where the pond's sprites are drawn now: where the alpha of a current crop (either of
    a crossfade) passes ``alpha``."""
    out = np.zeros(CANVAS[::-1], bool)
    for s in layer.pond.sprites:
        step = s.step or s.player.current()
        for r in {step.a, step.b}:
            i, flip = s.model.clip.source(r)
            crop = s.model.clip.crops[i][..., 3] > alpha
            if flip:
                crop = crop[:, ::-1]
            x, y = np.floor(np.array(step.pos) - s.model.clip.anchor(r)).astype(int)
            h, w = crop.shape
            padded = np.zeros((CANVAS[1] + 2 * h, CANVAS[0] + 2 * w), bool)
            padded[y + h:y + 2 * h, x + w:x + 2 * w] = crop  # off the canvas: cut
            out |= padded[h:h + CANVAS[1], w:w + CANVAS[0]]
    return out


def test_retention_removes_the_sprite_of_its_clip(layer):
    background = np.zeros((CANVAS[1], CANVAS[0], 3), np.uint8)
    with render.Renderer(layer.canvas.ctx, source_size=CANVAS, output_size=CANVAS,
                         frame_provider=lambda c, i: background) as flat:
        flat.draw([render.RegionLayer(0, ("other", 0), None, 0.0, "cut")])
        layer.forget(["fish1"])
        layer.frame(flat, None, None)
        assert [s.clip for s in layer.clips.values()] == ["fish2"]
        layer.forget(["fish2"])
        assert layer.frame(flat, None, None) is flat  # an empty pond: the picture alone
    assert all(sheet is None for sheet in layer.canvas._sheets)  # every crop left the GPU
    assert layer.board.info["sprites"]["count"] == 0


def test_the_section_is_checked_in_one_line_per_problem():
    with pytest.raises(ConfigError) as err:
        parse_config('[sprites]\ncapacity = 0\nmatte = "green"', "g.toml")
    assert err.value.problems == [
        "g.toml: sprites.capacity: must be at least 1, not 0 (an integer); write e.g. "
        "capacity = 6",
        'g.toml: sprites.matte: must be one of "auto", "background" or "depth", not "green" '
        "(a string)"]
    assert parse_config("", "g.toml").sprites.enabled is False


def test_the_matte_is_the_depth_one_when_the_clip_has_depth(tmp_path):
    """matte = "auto" takes the depth matte of a clip recorded with depth (frames decoded
    smaller get their depth shrunk with them); "depth" on a clip without it is refused."""
    from capture.depth_frames import NoDepth, read_depth
    from depth_clip import generate_depth_clip
    from installation.depth.matte import depth_mattes
    from installation.runtime.parts.prepare import decode_small
    from installation.runtime.parts.sprite_pond import sprite_masks
    generate_depth_clip(tmp_path / "library", "deep", frames=24, size=(160, 120), seed=2)
    info = ClipLibrary(str(tmp_path / "library")).get("deep")
    assert info.has_depth
    frames, _, _ = decode_small(info.video, 80, limit=20, at_most=True)
    assert frames.shape == (20, 60, 80, 3)  # halved, the first 20
    depths = [cv2.resize(read_depth(info.folder, i), (80, 60),
                         interpolation=cv2.INTER_NEAREST) for i in range(20)]
    want = [m > 127 for m in depth_mattes(frames, depths)]
    got = sprite_masks(frames, info, "auto", lambda: None)
    # the depth matte's GrabCut draws from OpenCV's global random state, so two calls differ
    # in a few outline pixels; "background" asks for another matte altogether
    assert all(w.sum() > 500 and (g != w).sum() <= 0.02 * w.sum() for g, w in zip(got, want))
    other = sprite_masks(frames, info, "background", lambda: None)
    assert max((o != w).sum() / w.sum() for o, w in zip(other, want)) > 0.1
    flat = still_clip(tmp_path / "flat", frames=10)
    with pytest.raises(NoDepth):
        sprite_masks(decode_small(flat.video, 240, limit=10, at_most=True)[0], flat, "depth",
                     lambda: None)


# --- a whole gallery run ------------------------------------------------------------------
PHASE = 2.5  # seconds of each stick direction, right first
SECONDS = 18.0  # the sprite joins after about 7 s: the recording, then its analysis


def right_then_left(t: float) -> dict:
    return {"X": 255 if int(t // PHASE) % 2 == 0 else 0}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A headless gallery whose camera replays a fish clip; the visitor pushes the stick
    right and left in turns while the recording, its sprite and the pond follow."""
    tmp = tmp_path_factory.mktemp("gallery")
    clip = write_sprite_clip(tmp / "fish", SPEC)
    rec = controller_recording(tmp / "stick.jsonl", SECONDS, right_then_left)
    cfg = gallery_config(
        tmp, f"replay:{clip}",
        recording='seconds = 4\ntrigger = "motion"\nmotion_threshold = 0.002\n'
                  'cooldown_seconds = 600',
        display=f'output = "video"\nsize = [{CANVAS[0]}, {CANVAS[1]}]\n'
                f'path = "{tmp / "out.avi"}"',
        controller=f'device = "replay:{rec}"',
        sprites="enabled = true\ncapacity = 3\ndirections = 8")
    rows, pictures, members = [], [], []

    def on_frame(g):
        sprites = g.pond.pond.sprites
        if not sprites:
            return
        members[:] = [(s.clip, s.plate) for s in g.pond.clips.values()]
        rows.append((g.clock(), g.stick, np.array(sprites[-1].player.pos)))
        if len(rows) % 10 == 1:
            pictures.append((g.pond.canvas.read(), sprite_cover(g.pond, 128)))

    gallery = Gallery(cfg, seconds=SECONDS, on_frame=on_frame)
    assert gallery.run() == 0
    return SimpleNamespace(tmp=tmp, gallery=gallery, rows=rows, pictures=pictures,
                           members=members)


@pytest.mark.realtime  # a recording, its analysis and the pond on the wall clock
def test_the_visitor_clip_joins_the_pond_and_is_drawn_where_it_swims(run):
    clips = ClipLibrary(str(run.tmp / "library")).clips()
    assert len(clips) == 1
    assert [name for name, _ in run.members] == [clips[0].name]
    assert not run.gallery.pond.clips  # the run's end released the pond
    assert len(run.pictures) >= 5, "the sprite joined too late to be seen"
    plate = cv2.resize(run.members[0][1], CANVAS)
    centres = []
    for image, covered in run.pictures:
        diff = np.abs(image.astype(int) - plate).max(axis=2) > 30
        ys, xs = np.nonzero(diff)
        assert 0.3 * covered.sum() < len(xs) < 1.5 * covered.sum()  # the fish, nothing else
        found = np.array([xs.mean(), ys.mean()])
        cy, cx = np.nonzero(covered)
        assert np.linalg.norm(found - (cx.mean(), cy.mean())) < 6
        centres.append(found)
    assert np.ptp(np.array(centres), axis=0).max() > 40  # it moves


@pytest.mark.realtime
def test_the_stick_steers_the_newest_sprite(run):
    """In every stick phase after the sprite joined (its first 0.8 s left to turn), the
    newest sprite swims the stick's way."""
    times = np.array([r[0] for r in run.rows])
    way = np.array([0 if r[1] is None else np.sign(r[1][0]) for r in run.rows])
    pos = np.array([r[2] for r in run.rows])
    cuts = np.flatnonzero(np.diff(way)) + 1
    phases = 0
    for part in np.split(np.arange(len(way)), cuts):
        settled = part[times[part] >= times[part[0]] + 0.8]
        if way[part[0]] == 0 or len(settled) < 20:
            continue
        moved = way[part[0]] * (pos[settled[-1], 0] - pos[settled[0], 0])
        assert moved > 20, f"{moved:.0f} px the stick's way in {len(settled)} frames"
        phases += 1
    assert phases >= 2
