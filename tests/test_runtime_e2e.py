"""The real runtime end to end on fixtures: the replay camera, a replayed controller recording,
headless output. A visitor clip is recorded while the texture plays, plays as soon as it is
playable, and the stick visibly steers it.

What these assert does not depend on how fast the machine is: the order of events, what was
played and steered, the display rate as an upper bound. How fast (the output's frame rate, the
time to playable) is benchmarks/runtime.py's to measure, against floors."""
from __future__ import annotations

import json
import time

import cv2
import numpy as np
import pytest

from capture import ClipLibrary, load_clip
from installation.runtime.gallery import Gallery
from runtime_helpers import HANG, Played, controller_recording, gallery_config, until

# camera, recorder, live analysis and display run in their own threads on the wall clock
pytestmark = pytest.mark.realtime

HOLDS = (10.0, 11.0)  # from 4 s on the stick is held right for 10 s, then left for 11, again
START = 4.0


def hold(t: float) -> tuple[int, float, float]:
    """The stick of the recording below at ``t``: +1 right, -1 left, 0 centred, and when that
    hold began and ends."""
    if t < START:
        return 0, 0.0, START
    cycle = sum(HOLDS)
    begin = START + (t - START) // cycle * cycle
    if t < begin + HOLDS[0]:
        return 1, begin, begin + HOLDS[0]
    return -1, begin + HOLDS[0], begin + cycle


def stick(t: float) -> dict:
    sign = hold(t)[0]
    return {"X": 255} if sign > 0 else {"X": 0} if sign < 0 else {}


def steered(rows) -> dict[int, list[int]]:
    """The finished clip's frames played while the stick was held right (+1) or left (-1),
    from a second into the hold or into the clip's playing, whichever came later."""
    final = [(t, f) for t, cid, f in rows if cid and not cid.startswith("live-")
             and f is not None]
    by_sign: dict[int, list[int]] = {1: [], -1: []}
    for t, f in final:
        sign, since, _ = hold(t)
        if sign and t >= max(since, final[0][0]) + 1.0:
            by_sign[sign].append(f)
    return by_sign


def held_through(rows, first: list) -> bool:
    """The finished clip has played through a whole hold right and a whole hold left
    (``first`` keeps the time it came on, so each frame looks at the newest row only)."""
    t, cid, _ = rows[-1]
    if not first and cid and not cid.startswith("live-"):
        first.append(t)
    if not first:
        return False
    whole, when = set(), first[0]
    while True:
        sign, since, end = hold(when)
        if end > t:
            return whole == {1, -1}
        if sign and since + 1.0 >= first[0]:
            whole.add(sign)
        when = end


def clip_directions(clip_path, fixture_frames, fixture_direction) -> np.ndarray:
    """Ground-truth direction of each recorded frame: match frame 0 to the fixture, then the
    camera replay runs on from there (looping)."""
    frames = load_clip(str(clip_path)).frames.astype(np.float32)
    ref = fixture_frames.astype(np.float32)
    offset = int(np.argmin([np.mean(np.abs(frames[0] - f)) for f in ref]))
    n = len(fixture_direction)
    return np.array([fixture_direction[(offset + k) % n] for k in range(len(frames))])


@pytest.fixture(scope="module")
def e2e(tmp_path_factory, fixture_clips):
    tmp = tmp_path_factory.mktemp("e2e")
    rec = controller_recording(tmp / "stick.jsonl", HANG, stick)
    cfg = gallery_config(tmp, f"replay:{fixture_clips['back_and_forth']}",
                         recording='seconds = 6\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                                   'cooldown_seconds = 600',
                         controller=f'device = "replay:{rec}"')
    # the run lasts until the finished clip has been steered both ways, however slow the machine
    played, first = Played(), []
    gallery = Gallery(cfg, seconds=HANG, on_frame=until(
        lambda g: held_through(played.rows, first), played))
    start = time.monotonic()
    assert gallery.run() == 0
    return tmp, gallery, played, time.monotonic() - start


def test_frames_are_rendered_at_the_display_rate(e2e):
    tmp, gallery, played, seconds = e2e
    cap = cv2.VideoCapture(str(tmp / "out.avi"))
    written = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    assert written == gallery.frames_drawn == len(played.rows) > 0
    assert cap.get(cv2.CAP_PROP_FPS) == 30.0  # the display's rate
    assert written <= seconds * 30 + 1  # never faster than the display rate
    ok, img = cap.read()
    assert ok and img.shape == (120, 160, 3)


def test_a_visitor_clip_is_recorded_and_plays_while_recording(e2e):
    tmp, gallery, played, _ = e2e
    clips = ClipLibrary(str(tmp / "library")).clips()
    assert len(clips) == 1 and clips[0].frames == 180
    live = [t for t, cid, _ in played.rows if cid and cid.startswith("live-")]
    assert live, "the clip never played while it was recorded"
    final = [t for t, cid, _ in played.rows if cid == clips[0].name]
    assert final, "the finished clip never took over"
    assert live[0] < final[0], f"playable only after {live[0]:.1f} s"  # while it was recorded
    assert gallery.board.snapshot()["time_to_playable"] is not None


def test_the_stick_steers_the_played_sequence(e2e, fixture_clips, truth):
    tmp, gallery, played, _ = e2e
    clip = ClipLibrary(str(tmp / "library")).clips()[0]
    fixture = load_clip(str(fixture_clips["back_and_forth"])).frames
    direction = clip_directions(clip.video, fixture, truth["back_and_forth"]["direction"])
    assert {cid for _, cid, _ in played.rows if cid and not cid.startswith("live-")} == {
        clip.name}
    frames = steered(played.rows)
    for sign in (1, -1):
        assert len(frames[sign]) > 100
        assert np.mean(direction[frames[sign]] == sign) > 0.85


def test_status_reports_the_run(e2e):
    _, gallery, _, _ = e2e
    snap = gallery.board.snapshot()
    assert snap["counters"]["frames_rendered"] == gallery.frames_drawn
    assert snap["counters"]["clips_recorded"] == 1
    assert snap["devices"]["controller"]["state"] == "ok"
    assert {name: part["state"] for name, part in snap["parts"].items()} == {
        "capture": "running", "analysis": "running", "live-analysis": "running",
        "playback": "running", "input": "running"}
    assert 0 < snap["fps"] <= 35  # the last 5 s, at most the 30 fps display rate
    json.dumps(snap)
