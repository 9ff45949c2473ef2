"""The opening clip (issue 24): a gallery given one starts on its texture, from the first frame,
while no library clip is ready, instead of black; the first library clip that is ready takes
over at once. Run on a clock that counts frames drawn (30 a second, unpaced)."""
from __future__ import annotations

import logging

import numpy as np

from capture import ClipLibrary, Recorder, load_clip
from installation.commands import demo
from installation.runtime.gallery import OPENING, Gallery
from runtime_helpers import gallery_config


def counted_gallery(cfg, seconds: float, opening: str, on_frame=None) -> Gallery:
    holder: list[Gallery] = []
    gallery = Gallery(cfg, seconds=seconds, pace=False, camera_pace=True, opening=opening,
                      clock=lambda: holder[0].frames_drawn / 30.0 if holder else 0.0,
                      on_frame=on_frame)
    holder.append(gallery)
    return gallery


def button_only(tmp_path, fixture_clips):
    """No visitor: recordings start only from the controller's button, and there is none."""
    return gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                          recording='seconds = 2\ntrigger = "button"')


def moving_share(frames: np.ndarray) -> float:
    f = frames.astype(np.int16)
    return float((np.abs(np.diff(f, axis=0)).reshape(len(f) - 1, -1).mean(axis=1) > 1.0).mean())


def test_an_empty_library_starts_on_the_opening_texture(tmp_path, fixture_clips, caplog):
    caplog.set_level(logging.INFO, "installation")
    shown: list[str | None] = []
    with demo.bundled_clip() as tree:
        gallery = counted_gallery(button_only(tmp_path, fixture_clips), 3.0, str(tree),
                                  lambda g: shown.append(g.show and g.show.clip_id))
        assert gallery.run() == 0
    frames = load_clip(str(tmp_path / "out.avi")).frames
    assert len(frames) == len(shown) == 90
    assert shown == [OPENING] * 90
    assert frames[0].mean() > 40  # the tree, not black
    assert moving_share(frames) >= 0.5
    assert gallery.opening.analysis.n == 68  # the whole tree clip, as a texture
    assert "playing opening" in caplog.messages


def test_an_opening_that_cannot_play_leaves_black_with_a_warning(tmp_path, fixture_clips,
                                                                 caplog):
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"RIFF not really a video" * 50)
    gallery = counted_gallery(button_only(tmp_path, fixture_clips), 1.0, str(bad))
    assert gallery.run() == 0 and gallery.opening is None
    frames = load_clip(str(tmp_path / "out.avi")).frames
    assert len(frames) == 30 and frames[0].mean() < 1.0
    assert any(r.levelno == logging.WARNING and r.getMessage().startswith(
        f"opening clip {bad} cannot play") for r in caplog.records)


def test_the_first_ready_library_clip_takes_over_at_once(tmp_path, fixture_clips):
    lib = ClipLibrary(str(tmp_path / "library"))
    frames = load_clip(str(fixture_clips["pendulum"])).frames
    rec = Recorder(lib).start("pendulum", fps=30.0, size=(frames.shape[2], frames.shape[1]),
                              source="test")
    for f in frames:
        rec.write(f)
    rec.finish()
    rows: list[tuple[str | None, bool]] = []

    def watch(g: Gallery) -> None:
        rows.append((g.show and g.show.clip_id, bool(g.parts.catalog.ready())))
        if sum(cid == "pendulum" for cid, _ in rows) >= 10:
            g.stop_requested.set()

    with demo.bundled_clip() as tree:
        # the bound is frames, not time: the catalog prepares the clip in its own thread
        gallery = counted_gallery(button_only(tmp_path, fixture_clips), 600.0, str(tree), watch)
        assert gallery.run() == 0
    clips = [cid for cid, _ in rows]
    assert clips[0] == OPENING  # the library clip was not ready yet: not black meanwhile
    switch = clips.index("pendulum")
    assert set(clips[:switch]) == {OPENING} and set(clips[switch:]) == {"pendulum"}
    # the tick after the catalog had the clip ready put it on screen (a crossfade into it)
    first_ready = next(i for i, (_, ready) in enumerate(rows) if ready)
    assert switch <= first_ready + 1
