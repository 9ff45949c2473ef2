"""What trust still lacked: the library's size on the status page, a stray lock in a published
clip, an analysis failure that must never take capture down, SIGTERM with a hostile controller,
the clip name checked before the camera opens, and play taking the method's options."""
from __future__ import annotations

import json
import logging
import os
import signal
import time
from datetime import datetime

import pytest

import capture.partial
import installation.runtime.parts.live_clip as live_module
from capture import ClipLibrary, Recorder, load_clip
from fake_clock import FakeClock
from helpers import ROOT, run_cli, start_cli, wait_for
from installation.cli import main
from installation.runtime.assemble import texture_settings
from installation.runtime.gallery import Gallery
from installation.runtime.parts.camera import CameraPart
from installation.runtime.parts.catalog import Catalog
from installation.runtime.parts.live_clip import LiveAnalysisPart, LiveClip
from installation.runtime.remote.board import BoardLogHandler, StatusBoard
from runtime_helpers import gallery_config
from test_capture_support import H, W, frame_image

FPS = 30.0
HOURS = '[[schedule.hours]]\ndays = "daily"\nopen = "10:00"\nclose = "18:00"\n'


def record(library: ClipLibrary, name: str, frames: int) -> None:
    rec = Recorder(library).start(name, fps=FPS, size=(W, H), source="test")
    for i in range(frames):
        rec.write(frame_image(i))
    rec.finish()


def bytes_on_disk(root) -> int:
    """The clips' files, counted here without the library's code."""
    return sum(entry.stat().st_size for clip in os.scandir(root) if not clip.name.startswith(".")
               for entry in os.scandir(clip.path))


# --- the library's size ----------------------------------------------------------------------
def test_the_catalog_scan_gives_the_library_size(tmp_path, fixture_clips):
    library = ClipLibrary(tmp_path / "library")
    record(library, "a", 20)
    record(library, "b", 40)
    settings = texture_settings(gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}"))
    clock = FakeClock(0.0)
    catalog = Catalog(library, settings, (W, H), clock=clock)
    assert catalog.library_totals is None  # not scanned yet: the status says nothing
    catalog.step()
    assert catalog.library_totals == (2, bytes_on_disk(library.root))
    before = catalog.library_totals[1]
    library.remove("b")
    clock.now += catalog.rescan_seconds + 1
    catalog.step()
    assert catalog.library_totals == (1, bytes_on_disk(library.root))
    assert 0 < catalog.library_totals[1] < before


def test_the_status_page_shows_the_library_size(tmp_path, fixture_clips):
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                         schedule='closed = "black"\n' + HOURS)
    library = ClipLibrary(str(cfg.library.store))
    record(library, "a", 20)
    record(library, "b", 30)
    expected = bytes_on_disk(library.root)

    def wait_for_the_scan(gallery):  # the catalog scans in its own thread
        wait_for(lambda: gallery.parts.catalog.library_totals is not None, seconds=60,
                 every=0.01, what="the catalog's scan")

    holder = []
    gallery = Gallery(cfg, seconds=1.0, pace=False, on_frame=wait_for_the_scan,
                      now=lambda: datetime(2026, 12, 14, 3, 0),  # closed: no camera
                      clock=lambda: holder[0].frames_drawn / 30.0 if holder else 0.0)
    holder.append(gallery)
    assert gallery.run() == 0
    status = gallery.board.snapshot()
    assert (status["library_clips"], status["library_bytes"]) == (2, expected)
    assert f"installation_library_bytes {expected}\n" in gallery.board.metrics()


# --- a stray lock in a published clip ------------------------------------------------------------
def test_a_stray_lock_in_a_published_clip_is_ignored_and_removed_on_open(tmp_path):
    root = tmp_path / "library"
    record(ClipLibrary(root), "a", 12)
    (root / "a" / "lock").write_text("")  # a crash left the recording's lock behind
    listed = ClipLibrary(root, recover=False).clips()  # ignored by the listing
    assert [c.name for c in listed] == ["a"] and (root / "a" / "lock").exists()
    library = ClipLibrary(root)
    assert sorted(os.listdir(root / "a")) == ["meta.json", "video.avi"]
    assert library.recovery_notes == ["removed the recording's leftover lock from clip 'a'"]
    [clip] = library.clips()
    assert clip.frames == 12 and len(load_clip(clip.video).frames) == 12  # playable
    assert ClipLibrary(root).recovery_notes == []  # said once


def test_a_crash_before_the_side_files_went_publishes_a_clean_clip(tmp_path, monkeypatch):
    root = tmp_path / "library"
    rec = Recorder(ClipLibrary(root)).start("a", fps=FPS, size=(W, H), source="test")
    for i in range(10):
        rec.write(frame_image(i))

    class Crash(Exception):
        pass

    def crash(folder):  # the process dies right after meta.json is written
        raise Crash
    with monkeypatch.context() as m:
        m.setattr(capture.partial, "drop_leftovers", crash)
        with pytest.raises(Crash):
            rec.finish()
    assert {"lock", "meta.json"} <= set(os.listdir(root / ".recording-a"))
    library = ClipLibrary(root)
    assert os.listdir(root) == ["a"]
    assert sorted(os.listdir(root / "a")) == ["meta.json", "video.avi"]
    assert [c.frames for c in library.clips()] == [10]


# --- an analysis failure never takes capture down -----------------------------------------------
class DegenerateAnalyzer:
    """Stands in for the incremental analyzer of a clip it cannot analyse: it takes ``good``
    frames, then raises as the real one does once its ingest thread failed."""

    made: list["DegenerateAnalyzer"] = []

    def __init__(self, params, *, dense_limit, good=5):
        self.appended, self.good, self.closed = 0, good, False
        self.snapshot = None
        DegenerateAnalyzer.made.append(self)

    def append(self, features):
        if self.appended >= self.good:
            raise RuntimeError("the incremental analyzer failed: degenerate clip")
        self.appended += 1

    def close(self):
        self.closed = True


@pytest.fixture
def degenerate(monkeypatch):
    DegenerateAnalyzer.made = []
    monkeypatch.setattr(live_module, "IncrementalAnalyzer", DegenerateAnalyzer)
    return DegenerateAnalyzer


@pytest.fixture
def board():
    board = StatusBoard()
    handler = BoardLogHandler(board)
    logging.getLogger().addHandler(handler)
    yield board
    logging.getLogger().removeHandler(handler)


def camera_part(tmp_path, fixture_clips, make_live):
    spec = f"replay:{fixture_clips['pendulum']}"
    library = ClipLibrary(tmp_path / "library")
    started, recorded = [], []
    part = CameraPart(spec, library, width=W, height=H, fps=FPS, record_seconds=1.0,
                      motion_threshold=0.01, on_clip=started.append, on_recorded=recorded.append,
                      make_live=make_live, source_options={"loop": True, "pace": False},
                      clock=FakeClock(0.0))
    return part, library, started, recorded


def analysis_warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.levelno == logging.WARNING and "live analysis" in r.getMessage()]


def test_an_analysis_failure_leaves_the_recording_whole(tmp_path, fixture_clips, degenerate,
                                                        board, caplog):
    settings = texture_settings(gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}"))
    part, library, started, recorded = camera_part(
        tmp_path, fixture_clips, lambda fps, size: LiveClip(fps, size, size, settings))
    part.setup()
    try:
        for _recording in range(2):  # and the next recording starts as usual
            part.request_recording()
            for _ in range(int(FPS) + 1):
                assert part.step()  # a raise here crashed the part and cut the recording
        assert not part.recording and part.clips_recorded == 2
        assert [r.frames for r in recorded] == [int(FPS)] * 2
        assert [c.frames for c in library.clips()] == [int(FPS)] * 2
        assert all(c.failed.startswith("live analysis failed") for c in started)
        assert all(a.closed for a in degenerate.made)
        assert len(analysis_warnings(caplog)) == 2  # once per recording, not once a frame
        errors = [e for e in board.snapshot()["recent_errors"] if "live analysis" in e["message"]]
        assert len(errors) == 2 and {e["part"] for e in errors} == {"live-analysis"}
    finally:
        part.teardown()


def test_an_analyzer_that_cannot_even_start_leaves_the_recording_whole(tmp_path, fixture_clips,
                                                                       board, caplog):
    def make_live(fps, size):
        raise ValueError("the clip's parameters give no analysis")
    part, library, started, recorded = camera_part(tmp_path, fixture_clips, make_live)
    part.setup()
    try:
        part.request_recording()
        for _ in range(int(FPS) + 1):
            assert part.step()
        assert started == [] and [r.frames for r in recorded] == [int(FPS)]
        assert len(analysis_warnings(caplog)) == 1
        assert any("no analysis" in e["message"] for e in board.snapshot()["recent_errors"])
    finally:
        part.teardown()


def test_the_live_part_gives_up_on_a_clip_whose_analysis_raises(tmp_path, fixture_clips,
                                                                degenerate, caplog):
    settings = texture_settings(gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}"))
    clip = LiveClip(FPS, (W, H), (W, H), settings)
    for i in range(3):
        clip.add(i, frame_image(i))

    class Snapshot:
        playable, frames = True, 3

    def snapshot_analysis(snap=None):  # IncrementalAnalyzer.snapshot_analysis(snap)
        raise FloatingPointError("every frame is the same")
    clip.analyzer.snapshot, clip.analyzer.snapshot_analysis = Snapshot(), snapshot_analysis
    part = LiveAnalysisPart(settings, (W, H), clock=FakeClock(0.0))
    part.follow(clip)
    assert part.step()  # a raise here crashed the part, which then retried the clip forever
    assert clip.failed == "live analysis failed: every frame is the same" and clip.done
    assert not part.step() and len(analysis_warnings(caplog)) == 1


@pytest.mark.realtime  # a whole gallery run: camera, analysis and picture threads
def test_a_gallery_keeps_recording_when_the_analysis_fails(tmp_path, fixture_clips, degenerate):
    cfg = gallery_config(tmp_path, f"replay:{fixture_clips['back_and_forth']}",
                         recording=('seconds = 1\ntrigger = "motion"\nmotion_threshold = 0.005\n'
                                    'cooldown_seconds = 0'))
    deadline = time.monotonic() + 120  # a hang bound

    def until_two_clips(gallery):
        if gallery.parts.camera.clips_recorded >= 2 or time.monotonic() > deadline:
            gallery.stop_requested.set()

    gallery = Gallery(cfg, on_frame=until_two_clips)
    assert gallery.run() == 0
    status = gallery.board.snapshot()
    assert gallery.parts.camera.clips_recorded >= 2
    assert status["parts"]["capture"]["restarts"] == 0
    assert [c.frames for c in ClipLibrary(str(cfg.library.store)).clips()][:2] == [30, 30]
    assert any(e["part"] == "live-analysis" and "degenerate clip" in e["message"]
               for e in status["recent_errors"])


# --- SIGTERM while a hostile controller was offered -------------------------------------------
GAMEPAD = "05010905a101"
REPORT_COUNT_2_31 = GAMEPAD + "7501" "97" + (2 ** 31).to_bytes(4, "little").hex() + \
    "0509190129ff" "8102" "c0"


@pytest.mark.realtime  # a real process, signalled on the wall clock
def test_sigterm_ends_run_cleanly_with_a_hostile_controller(tmp_path, fixture_clips):
    bomb = tmp_path / "bomb.jsonl"
    bomb.write_text(f'{{"descriptor": "{REPORT_COUNT_2_31}"}}\n{{"t": 0, "report": "00"}}\n')
    log = tmp_path / "log.jsonl"
    config = tmp_path / "gallery.toml"
    config.write_text(f"""
[camera]
source = "replay:{fixture_clips['pendulum']}"
[library]
store = "{tmp_path / 'library'}"
[display]
output = "headless"
size = [160, 120]
[controller]
device = "replay:{bomb}"
[status]
listen = "127.0.0.1:0"
[logging]
path = "{log}"
""")
    proc = start_cli("run", "--config", str(config))
    try:
        def refused() -> list:
            assert proc.poll() is None, "the gallery exited by itself"
            lines = log.read_text().splitlines() if log.exists() else []
            return [json.loads(x) for x in lines if "report descriptor is refused" in x]
        found = wait_for(refused, seconds=60, every=0.2, what="the refused descriptor logged")
        assert "Report Count 2147483648" in found[0]["message"]
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)  # it spun forever and ignored the signal
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "stopping after" in err


# --- the clip name before the camera -------------------------------------------------------------
def test_record_refuses_a_hidden_name_before_opening_the_source(tmp_path, capsys):
    store = tmp_path / "store"
    code = main(["record", "--source", f"replay:{ROOT / 'fixtures' / 'clips' / 'pendulum.avi'}",
                 "--frames", "5", "--store", str(store), "--name", ".hidden"])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    assert captured.err.splitlines() == [
        "installation record: error: '.hidden' is not a clip name (no slashes, no leading dot, "
        "no control characters); choose another name"]
    assert not store.exists()


# --- play takes the method's options ------------------------------------------------------------
class Prepared(Exception):
    """Stops play once it has said how it would analyse the clip."""


def play_params(monkeypatch, *args: str):
    import installation.runtime.parts.prepare as prepare
    seen = []

    def prepare_clip(path, clip_id, size, settings, **kwargs):
        seen.append(settings.params)
        raise Prepared
    monkeypatch.setattr(prepare, "prepare_clip", prepare_clip)
    monkeypatch.setenv("DISPLAY", ":0")  # only looked for: prepare_clip stops it before a window
    with pytest.raises(Prepared):
        main(["play", str(ROOT / "fixtures" / "clips" / "pendulum.avi"), *args])
    return seen[0]


def test_play_passes_the_method_options_to_its_analysis(tmp_path, monkeypatch):
    params = play_params(monkeypatch, "--alpha", "0.99", "--taps", "1", "--p", "1.5",
                         "--min-gap", "20", "--prune", "0.05", "--sigma-multiple", "0.2",
                         "--feature-width", "32", "--jump-rate", "1.0")
    assert (params.alpha, params.taps, params.p, params.min_gap, params.prune_threshold,
            params.sigma_multiple, params.feature_width, params.jump_rate) == \
        (0.99, 1, 1.5, 20, 0.05, 0.2, 32, 1.0)
    assert play_params(monkeypatch, "--sigma", "0.3").sigma == 0.3
    config = tmp_path / "gallery.toml"  # the config's, unless the command line says otherwise
    config.write_text("[texture]\nalpha = 0.98\ntaps = 3\n")
    params = play_params(monkeypatch, "--config", str(config), "--taps", "1")
    assert (params.alpha, params.taps) == (0.98, 1)


def test_play_accepts_alpha_and_refuses_a_bad_value(display):
    clip = str(ROOT / "fixtures" / "clips" / "pendulum.avi")
    res = run_cli("play", clip, "--alpha", "0.99", "--seconds", "1", "--controller", "none")
    assert res.returncode == 0, res.stderr
    for option, value in (("--alpha", "1.5"), ("--min-gap", "0"), ("--target", "0:10")):
        res = run_cli("play", clip, option, value, "--seconds", "1", "--controller", "none")
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and option in lines[0], res.stderr
