"""The pond the gallery drives: at most K sprites, the newest steered, the others wandering,
all on the canvas and apart, drawn by the sprite renderer, the sheets of those who left
released."""
from __future__ import annotations

import numpy as np
import pytest

import sprite_clip
from installation.sprites.extract import extract_sprites
from installation.sprites.model import analyze_sprite
from installation.sprites.pond import Pond
from installation.texture.analysis import TextureParams
from render.sprites import SpriteRenderer

SIZE = (480, 360)


@pytest.fixture(scope="module")
def models():
    out = []
    for seed, body in ((41, (22, 8)), (42, (26, 9))):
        frames, masks, _ = sprite_clip.make_sprite_clip(
            sprite_clip.SpriteClipSpec(frames=150, seed=seed, body=body))
        out.append(analyze_sprite(extract_sprites(np.array(frames), masks, 30.0, mirror=True),
                                  TextureParams()))
    return out


def test_capacity_the_newest_steered_the_others_wander(models):
    pond = Pond(SIZE, capacity=3, seed=1)
    ids = [pond.add(models[k % 2]) for k in range(4)]
    assert [s.id for s in pond.sprites] == ids[1:]  # the oldest left
    start = [s.player.pos.copy() for s in pond.sprites]
    track = []
    for _ in range(150):
        steps = pond.step((-1.0, 0.0))  # the stick held left
        assert len(steps) == 3
        track.append([s.pos for s in steps])
    track = np.array(track)
    assert track[-1, 2, 0] < start[2][0] - 60  # the newest went left
    assert (np.diff(track[:, 2, 0]) < 0).mean() > 0.8
    assert not all((np.diff(track[:, k, 0]) < 0).mean() > 0.8 for k in (0, 1))


def test_sprites_stay_on_the_canvas_and_apart(models):
    pond = Pond(SIZE, capacity=4, seed=2)
    for k in range(4):
        pond.add(models[k % 2])
    radius = np.array([s.model.radius for s in pond.sprites])
    close = 0
    for _ in range(450):
        steps = pond.step(None)
        pos = np.array([s.pos for s in steps])
        for s, p in zip(pond.sprites, pos):
            e = s.model.extents[s.player.frame]
            assert p[0] + e[0] >= 0 and p[1] + e[1] >= 0
            assert p[0] + e[2] <= SIZE[0] and p[1] + e[3] <= SIZE[1]
        d = np.linalg.norm(pos[:, None] - pos[None], axis=2) + np.eye(len(pos)) * 1e9
        close += (d < 0.5 * (radius[:, None] + radius[None])).any()
    assert close / 450 < 0.05, f"sprites overlapped on {close} of 450 frames"


def test_draw_uploads_once_and_releases_who_left(gl, models):
    background = np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)
    with SpriteRenderer(gl, SIZE, background) as renderer:
        pond = Pond(SIZE, capacity=2, seed=3)
        pond.add(models[0])
        pond.add(models[1])
        pond.step(None)
        pond.draw(renderer)
        image = renderer.read()
        for s in pond.sprites:
            x, y = np.round(s.step.pos).astype(int)
            assert np.abs(image[y - 2:y + 3, x - 2:x + 3].astype(int) - 90).max() > 30
        sheets = [s.sheet for s in pond.sprites]
        pond.step(None)
        pond.draw(renderer)
        assert [s.sheet for s in pond.sprites] == sheets  # uploaded once
        pond.add(models[0])  # the oldest leaves
        pond.step(None)
        pond.draw(renderer)
        assert renderer._sheets[sheets[0]] is None and renderer._sheets[sheets[1]] is not None
