"""Soft edges in the runtime: ``[display] blend`` is the last pass over whatever drew the
picture. Here the sprites' pond draws over the flat texture, and the picture the output
writes is the pond's own, its band ramped with the documented weights: the fish in the band
fades with the texture under it, where a blend of the flat picture alone would leave it whole.
Then the whole gallery runs with the blend, the portrait and the pond on together, and the
technician's preview shows the soft edges as the projector does.
"""
from __future__ import annotations

import cv2
import numpy as np

from capture import ClipLibrary, Recorder, load_clip
from installation.runtime.config import parse_config
from installation.runtime.display import BlendedOutput, make_output
from installation.runtime.gallery import Gallery
from installation.runtime.remote.board import StatusBoard
from render_helpers import gl  # noqa: F401 - the module's GL context
from runtime_helpers import gallery_config
from test_runtime_sprites import CANVAS, pond_over_texture

GAMMA = 2.2


def config(tmp_path, band: str):
    return parse_config(f"""
[display]
output = "png"
path = "{tmp_path / 'png'}"
size = [{CANVAS[0]}, {CANVAS[1]}]
blend = {{ {band}, gamma = {GAMMA} }}
[sprites]
enabled = true
capacity = 1
directions = 8
""", "g.toml")


def test_the_pond_picture_is_soft_edged_as_the_output_takes_it(gl, tmp_path):  # noqa: F811
    cfg = config(tmp_path, "left = 1")
    with pond_over_texture(gl, cfg.sprites, tmp_path, seed=4) as (picture, texture):
        expected = picture.read()
        fish = np.abs(expected.astype(int) - texture).max(axis=2) > 30
        assert fish.sum() > 200
        columns = np.flatnonzero(fish.any(axis=0))
        # a band from the nearer side reaching twice as far as the fish: it lies mid-ramp
        if columns.mean() < CANVAS[0] / 2:
            edge, width = "left", min(2 * int(columns.max()) + 8, CANVAS[0])
        else:
            edge, width = "right", min(2 * (CANVAS[0] - int(columns.min())) + 8, CANVAS[0])
        cfg = config(tmp_path, f"{edge} = {width}")
        output = make_output(cfg, gl, 30.0, pace=False)
        assert isinstance(output, BlendedOutput)
        with output:
            output.write(picture)
    written = cv2.imread(str(tmp_path / "png" / "frame_000000.png"))
    weights = cfg.display.blend.edge_blend().weights(CANVAS)[..., None]
    light = (expected.astype(np.float64) / 255.0) ** GAMMA * weights
    want = np.clip(np.rint(255.0 * light ** (1.0 / GAMMA)), 0, 255)
    assert np.abs(written.astype(int) - want).max() <= 1
    inside = (weights[..., 0] == 1.0)
    assert np.array_equal(written[inside], expected[inside])  # outside the band: untouched
    in_band = fish & (weights[..., 0] < 0.9)
    assert in_band.sum() > 20 and np.abs(written.astype(int) - expected)[in_band].mean() > 10


def test_a_gallery_with_the_portrait_and_the_pond_shows_its_edges_soft(tmp_path, fixture_clips):
    """The whole runtime with blend, portrait and sprites on (the config refused them together
    before): once a library clip plays, each picture the outputs take is ramped to black at
    its left edge, where the flat picture under it is lit, and the clip shows beyond it; the
    preview the status page serves is that picture, not the one before the soft edges."""
    clip = load_clip(str(fixture_clips["dead_end"]))
    rec = Recorder(ClipLibrary(str(tmp_path / "library"))).start(
        "dead_end", fps=30.0, size=(clip.frames.shape[2], clip.frames.shape[1]), source="test")
    for frame in clip.frames:
        rec.write(frame)
    rec.finish()
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                         display='output = "headless"\nsize = [160, 120]\nportrait = true\n'
                                 'blend = { left = 40 }', sprites="enabled = true",
                         recording='trigger = "button"',  # no visitor clip: the library's
                         attract="clip_seconds = 600\nidle_seconds = 0.1")  # at once
    taken: list[np.ndarray] = []
    flat: list[np.ndarray] = []  # the renderer's picture under the portrait and the pond
    outputs = []
    previews: list[tuple[np.ndarray, np.ndarray]] = []  # (the preview, the output's picture)
    board = StatusBoard()
    last_seq = [0]

    def watch(g: Gallery) -> None:
        outputs.append(g.parts.output)
        board.ask_preview()  # somebody watches the page: the loop hands it pictures
        seq, image = board.preview()
        if g.show is not None and g.show.clip_id == "dead_end":
            taken.append(g.parts.output.picture.read())
            flat.append(g.parts.renderer.read())
            if seq != last_seq[0]:  # handed over by this frame's present
                previews.append((image, taken[-1]))
        last_seq[0] = seq
        if len(taken) >= 10 and previews:
            g.stop_requested.set()

    gallery = Gallery(cfg, seconds=240.0, board=board, on_frame=watch)  # paced: the analysis
    assert gallery.run() == 0  # gets the cores while the loop waits for it
    assert isinstance(outputs[-1], BlendedOutput) and len(taken) >= 10 and previews
    for picture, under in zip(taken, flat):
        assert under[:, 0].max() > 40  # unramped, the edge would show
        assert picture[:, 0].max() <= 8  # w^(1/2.2) of the first column: under 0.03
        assert picture[:, 60:].max() > 100  # the clip is there beyond the band
    for preview, picture in previews:
        assert np.array_equal(preview, picture)  # the ramped picture, its first column dark
        assert preview[:, 0].max() <= 8
