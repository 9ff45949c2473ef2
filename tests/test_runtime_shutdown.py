"""The gallery's shutdown (issue 25): bounded, in order, and safe for the clip being recorded.

The supervisor asks every part at once and joins each against one shared budget; a part whose
thread has not ended by then is named and left behind (the process leaves past it). The camera
releases its source before it finishes the recording, so a finish held up by the disk (an fsync
on a loaded machine, injected here) neither keeps the camera open nor costs a frame: what the
next start would find is a partial that recovers to every frame appended. Nothing here judges
speed: each test waits on conditions, and the budget only bounds a wait that a held fsync
would make endless.
"""
from __future__ import annotations

import logging
import os
import shutil
import threading
from contextlib import contextmanager

import pytest

import helpers
from capture import ClipLibrary, Recorder, load_clip
from installation.runtime.assemble import texture_settings
from installation.runtime.ops.signals import ShutdownStack
from installation.runtime.parts.camera import CameraPart
from installation.runtime.parts.live_clip import LiveClip
from installation.runtime.parts.supervisor import Part, Supervisor
from runtime_helpers import gallery_config

BUDGET = 1.0  # the supervisor's stop budget in these tests: only the held part waits it out


class Quick(Part):
    """A part like the analyses: nothing to do, a teardown that says it ran."""

    def __init__(self, name: str):
        super().__init__()
        self.name = name
        self.torn = threading.Event()

    def step(self) -> bool:
        return False

    def teardown(self) -> None:
        self.torn.set()


class Held(Quick):
    """A part whose teardown waits on ``release`` (a finish stuck on the disk)."""

    def __init__(self):
        super().__init__("held")
        self.release, self.tearing = threading.Event(), threading.Event()

    def teardown(self) -> None:
        self.tearing.set()
        self.release.wait()
        super().teardown()


def test_the_supervisor_joins_the_parts_it_can_within_one_budget_and_names_the_rest(caplog):
    first, held, last = Quick("first"), Held(), Quick("last")
    sup = Supervisor([first, held, last])
    sup.start()
    helpers.wait_for(lambda: all(p.alive for p in (first, held, last)), what="three parts up")
    thread = held._thread
    with caplog.at_level(logging.DEBUG, "installation.runtime.parts.supervisor"):
        left = sup.stop(timeout=BUDGET)
    assert left == ["held"]
    # the parts after the held one were asked at the same moment and joined all the same
    assert first.torn.is_set() and last.torn.is_set() and not first.alive and not last.alive
    assert held.tearing.is_set() and thread.is_alive() and not held.torn.is_set()
    assert any(r.levelno == logging.WARNING and r.getMessage().startswith("held did not stop")
               for r in caplog.records)
    stopped = {r.stop: r.seconds for r in caplog.records if hasattr(r, "stop")}
    assert set(stopped) == {"part first", "part last"}  # the held one has not stopped yet
    assert all(s >= 0 for s in stopped.values())
    held.release.set()
    helpers.wait_for(lambda: not thread.is_alive(), what="the held part to end once released")
    assert held.torn.is_set()


class HeldDisk:
    """``open_file`` for the recorder: real files whose ``fileno()`` (asked for by ``os.fsync``
    alone: frames are written and flushed without it) waits on ``release`` while ``hold`` is
    set, as an fsync does on a disk that other work keeps busy; while ``hold_writes`` is set,
    a write waits so too. ``writes`` counts the writes done."""

    def __init__(self):
        self.hold, self.hold_writes, self.release, self.waiting = (
            threading.Event() for _ in range(4))
        self.writes = 0

    def open(self, path, mode="r"):
        disk, file = self, open(path, mode)

        def held(flag):
            if flag.is_set():
                disk.waiting.set()
                disk.release.wait()

        class File:
            def fileno(self):
                held(disk.hold)
                return file.fileno()

            def write(self, data):
                held(disk.hold_writes)
                done = file.write(data)
                disk.writes += 1
                return done

            def __getattr__(self, name):
                return getattr(file, name)

        return File()


def analysis_threads(besides=()) -> set[threading.Thread]:
    """The incremental analyzers' threads alive in this process (a live clip's ingest and
    refresh), but for ``besides`` (those of other tests, left to end as they may)."""
    return {t for t in threading.enumerate() if t.name.startswith("texture-")} - set(besides)


def next_start(library_root, tmp_path) -> ClipLibrary:
    """The library as the next start would open it if the process left now: a copy, which
    no lock of this process holds, so its recording is recovered."""
    copy = tmp_path / f"next-start-{len(os.listdir(tmp_path))}"
    shutil.copytree(library_root, copy)
    return ClipLibrary(str(copy))


@contextmanager
def recording_camera(tmp_path, clip, disk):
    """A camera part recording ``clip`` (paced, looped) into a library whose fsyncs ``disk``
    can hold, supervised beside a quick part; yields (supervisor, camera, quick, library, the
    live clips the camera started)."""
    spec = f"replay:{clip}"
    settings = texture_settings(gallery_config(tmp_path, spec))
    library = ClipLibrary(str(tmp_path / "library"))
    recorder = Recorder(library, open_file=disk.open, sync_interval=3600.0)
    lives = []
    camera = CameraPart(spec, library, width=160, height=120, fps=30.0, record_seconds=600.0,
                        motion_threshold=1.0, on_clip=lives.append,
                        on_recorded=lambda info: None,
                        make_live=lambda fps, size: LiveClip(fps, size, size, settings),
                        source_options={"loop": True, "pace": True}, recorder=recorder)
    quick = Quick("analysis")
    sup = Supervisor([camera, quick])
    camera.request_recording()
    sup.start()
    try:
        yield sup, camera, quick, library, lives
    finally:
        disk.release.set()
        sup.stop(timeout=30)


def test_a_finish_held_by_the_disk_leaves_the_camera_closed_and_its_clip_recoverable(
        tmp_path, fixture_clips, caplog):
    disk, others = HeldDisk(), analysis_threads()
    with recording_camera(tmp_path, fixture_clips["pendulum"], disk) as (sup, camera, quick,
                                                                          library, lives):
        helpers.wait_for(lambda: camera.recorder.frames_written >= 15, what="15 frames recorded")
        assert len(lives) == 1 and analysis_threads(others)  # the live analysis runs
        source, thread = camera.source, camera._thread
        disk.hold.set()  # from now on every fsync waits: the finish cannot complete
        with caplog.at_level(logging.WARNING):
            left = sup.stop(timeout=BUDGET)
        assert left == ["capture"] and thread.is_alive()
        assert disk.waiting.is_set()  # the camera's thread waits in the recording's fsync
        assert quick.torn.is_set() and not quick.alive  # the other parts stopped all the same
        assert not source.is_open and camera.source is None and not camera.connected
        # its live analysis was told no more frames come: its threads end though the finish
        # is held (they computed through the shutdown, taking the interpreter from it)
        helpers.wait_for(lambda: not analysis_threads(others),
                         what="the live analysis' threads to end")
        written = camera.recorder.frames_written

        assert any(e.startswith(".recording-") for e in os.listdir(library.root))
        [kept] = next_start(library.root, tmp_path).clips()
        assert kept.recovered and kept.frames == written  # every frame appended, no fewer
        assert len(load_clip(kept.video).frames) == written

        disk.release.set()  # the disk answers: the left-behind thread finishes the clip
        helpers.wait_for(lambda: not thread.is_alive(), what="the camera's thread to finish")
    [clip] = ClipLibrary(str(library.root), recover=False).clips()
    assert not clip.recovered and clip.frames == written
    assert not any(e.startswith(".") for e in os.listdir(library.root))


def test_every_frame_the_writer_appended_is_in_the_file_at_once(tmp_path, fixture_clips):
    """Not only at a sync: a process that leaves between two (past a shutdown's budget, or
    killed) keeps every frame appended, where a buffered tail was lost."""
    disk = HeldDisk()
    with recording_camera(tmp_path, fixture_clips["pendulum"], disk) as (sup, camera, _, library,
                                                                          _):
        # the writes themselves: frames_written can run a frame ahead of the file's writes
        helpers.wait_for(lambda: disk.writes - 1 >= 10, what="10 frames appended")
        disk.hold_writes.set()  # the writer stops at its next frame's write
        helpers.wait_for(disk.waiting.is_set, what="the writer held at a write")
        appended = disk.writes - 1  # the video's header, then one write per frame
        [kept] = next_start(library.root, tmp_path).clips()
        assert appended >= 10 and kept.recovered and kept.frames == appended


def test_the_shutdown_stack_releases_in_reverse_and_times_each(caplog):
    order = []

    class Context:
        def __init__(self, name):
            self.name = name

        def __enter__(self):
            order.append(f"enter {self.name}")
            return self

        def __exit__(self, *exc):
            order.append(f"exit {self.name}")

    def fail():
        order.append("fail")
        raise OSError("the release failed")

    with caplog.at_level(logging.DEBUG, "installation.runtime.ops.signals"):
        with pytest.raises(OSError, match="the release failed"):
            with ShutdownStack() as stack:
                assert stack.enter_context(Context("gl")).name == "gl"
                stack.callback(fail)
                stack.callback(order.append, "parts")
    # an ExitStack's order, and a release that raises neither stops the others nor is lost
    assert order == ["enter gl", "parts", "fail", "exit gl"]
    timed = [r.stop for r in caplog.records if hasattr(r, "stop")]
    assert timed == ["release list.append", "release test_the_shutdown_stack_releases_in_"
                     "reverse_and_times_each.<locals>.fail", "release Context", "release all"]
    assert all(r.seconds >= 0 for r in caplog.records if hasattr(r, "stop"))


def test_the_shutdown_stack_gives_each_wait_what_is_left_of_one_deadline():
    """A release that returns late (a part's join kept from the interpreter by threads still
    computing) leaves the waits after it only the rest of the stack's budget, and whoever
    waits after the stack (the status server's close) the rest of that: on an injected clock."""
    now = [100.0]
    given = []

    def slow_part(timeout):  # asked for at most its cap, it came back 1.5 s later
        given.append(("slow part", timeout))
        now[0] += 1.5

    def part(timeout):  # waits out whatever it is given
        given.append(("part", timeout))
        now[0] += timeout

    stack = ShutdownStack(budget=2.0, clock=lambda: now[0])
    assert stack.left() == 2.0  # before the unwinding: the whole budget
    with stack:
        stack.bounded(part, cap=1.0)
        stack.bounded(slow_part, cap=1.0)
    assert given == [("slow part", 1.0), ("part", 0.5)]
    assert stack.left() == 0.0  # nothing left for a wait after the stack


def test_the_status_server_closes_past_a_request_still_being_answered(monkeypatch):
    """A preview waiting for a fresh picture when the loop has stopped (none will come; the
    wait made endless here) is cancelled at the close: the server's thread ends within the
    close's bound and the client gets an answer. Before, the close waited on the handler (for
    aiohttp's default minute) and left the thread behind after its own 5 s."""
    from installation.runtime.remote import web_routes
    from installation.runtime.remote.board import StatusBoard
    from installation.runtime.remote.web_server import StatusServer
    from web_helpers import call

    monkeypatch.setattr(web_routes, "PREVIEW_WAIT_SECONDS", 3600.0)
    board = StatusBoard()
    server = StatusServer(board, "127.0.0.1:0")
    answers = []

    def ask():
        try:
            answers.append(call(server.url + "/preview.jpg")[0])
        except OSError as exc:  # the connection closed under the request: an answer too
            answers.append(exc)

    client = threading.Thread(target=ask, daemon=True)
    client.start()
    helpers.wait_for(board.preview_wanted, what="the preview waiting for a picture")
    server.close(timeout=30.0)  # only a hang guard: the handler is cancelled at once
    assert not server._thread.is_alive()
    helpers.wait_for(lambda: answers, what="the client's answer")


def test_the_gallery_holds_the_analyses_solver_before_any_part_starts():
    """scipy.optimize comes with the gallery's modules, in the main thread. Imported lazily by
    the first analysis, it was imported in a part's thread, in 6 of 11 slow shutdowns traced
    at the moment the main thread was kept from the interpreter (an import holds it through)."""
    import subprocess
    import sys

    probe = ("import sys; import installation.runtime.gallery; "
             "print('scipy.optimize' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300, cwd=os.path.dirname(os.path.dirname(__file__)))
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True"]
