"""The technician's page server on its own (no gallery): ``/status`` and ``/metrics`` byte for
byte as the standard-library server answered them, the token rule for the page and its routes,
and the answers of the action routes while nothing runs the actions."""
from __future__ import annotations

import json
import threading
import time

import cv2
import numpy as np
import pytest

from capture import load_clip
from fake_clock import FakeClock
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.web_server import StatusServer
from web_helpers import TOKEN, call, call_json, seed_library

# What the standard-library server answered for the board below (recorded from it before the
# move to aiohttp, with TZ=UTC): the format monitoring scrapes must not change by a byte.
STATUS_BEFORE = (
    b'{\n'
    b'  "uptime_seconds": 12.5,\n'
    b'  "started": "2023-11-14T22:13:20+00:00",\n'
    b'  "now": "2023-11-14T22:13:20+00:00",\n'
    b'  "fps": 29.97,\n'
    b'  "open": true,\n'
    b'  "library_clips": 3,\n'
    b'  "library_bytes": 123456,\n'
    b'  "time_to_playable": 0.75,\n'
    b'  "state": "attract",\n'
    b'  "clip": "2024-06-03T10-00-00",\n'
    b'  "regions": [\n'
    b'    1,\n'
    b'    2\n'
    b'  ],\n'
    b'  "dropped_frames": 4,\n'
    b'  "devices": {\n'
    b'    "camera": {\n'
    b'      "state": "ok",\n'
    b'      "since": "2023-11-14T22:13:20+00:00",\n'
    b'      "detail": "v4l2:/dev/video0"\n'
    b'    },\n'
    b'    "controller": {\n'
    b'      "state": "missing",\n'
    b'      "since": "2023-11-14T22:13:20+00:00",\n'
    b'      "detail": ""\n'
    b'    }\n'
    b'  },\n'
    b'  "parts": {\n'
    b'    "capture": {\n'
    b'      "state": "running",\n'
    b'      "since": "2023-11-14T22:13:20+00:00",\n'
    b'      "restarts": 1\n'
    b'    },\n'
    b'    "odd\\"part\\\\": {\n'
    b'      "state": "failed",\n'
    b'      "since": "2023-11-14T22:13:20+00:00",\n'
    b'      "restarts": 0\n'
    b'    }\n'
    b'  },\n'
    b'  "counters": {\n'
    b'    "frames_rendered": 300,\n'
    b'    "dropped_frames": 4,\n'
    b'    "clips_recorded": 1,\n'
    b'    "visitor_sessions": 0\n'
    b'  },\n'
    b'  "errors_total": 1,\n'
    b'  "recent_errors": [\n'
    b'    {\n'
    b'      "time": "2023-11-14T22:13:20+00:00",\n'
    b'      "part": "capture",\n'
    b'      "message": "camera \\"front\\" stalled <b>"\n'
    b'    }\n'
    b'  ]\n'
    b'}\n'
)
METRICS_BEFORE = (
    b'# HELP installation_uptime_seconds Seconds since the runtime started.\n'
    b'# TYPE installation_uptime_seconds gauge\n'
    b'installation_uptime_seconds 12.5\n'
    b'# HELP installation_fps Frames per second shown, as last measured.\n'
    b'# TYPE installation_fps gauge\n'
    b'installation_fps 29.97\n'
    b'# HELP installation_open 1 while the gallery is open by its schedule, else 0.\n'
    b'# TYPE installation_open gauge\n'
    b'installation_open 1\n'
    b'# HELP installation_library_clips Clips in the library, as of its last scan.\n'
    b'# TYPE installation_library_clips gauge\n'
    b'installation_library_clips 3\n'
    b"# HELP installation_library_bytes Bytes the library's clips take on disk, "
    b"as of its last scan.\n"
    b'# TYPE installation_library_bytes gauge\n'
    b'installation_library_bytes 123456\n'
    b'# HELP installation_time_to_playable Seconds from the start of the last visitor recording '
    b'until it played.\n'
    b'# TYPE installation_time_to_playable gauge\n'
    b'installation_time_to_playable 0.75\n'
    b'# HELP installation_frames_rendered_total Frames drawn to the output.\n'
    b'# TYPE installation_frames_rendered_total counter\n'
    b'installation_frames_rendered_total 300\n'
    b'# HELP installation_dropped_frames_total Frames that never reached the viewer '
    b'(late or skipped).\n'
    b'# TYPE installation_dropped_frames_total counter\n'
    b'installation_dropped_frames_total 4\n'
    b'# HELP installation_clips_recorded_total Visitor clips recorded into the library.\n'
    b'# TYPE installation_clips_recorded_total counter\n'
    b'installation_clips_recorded_total 1\n'
    b'# HELP installation_visitor_sessions_total Visitor sessions started '
    b'(someone took the controller or was seen).\n'
    b'# TYPE installation_visitor_sessions_total counter\n'
    b'installation_visitor_sessions_total 0\n'
    b'# HELP installation_errors_total Errors reported by any part.\n'
    b'# TYPE installation_errors_total counter\n'
    b'installation_errors_total 1\n'
    b'# HELP installation_part_restarts_total Restarts of each runtime part.\n'
    b'# TYPE installation_part_restarts_total counter\n'
    b'installation_part_restarts_total{part="capture"} 1\n'
    b'installation_part_restarts_total{part="odd\\"part\\\\"} 0\n'
    b'# HELP installation_part_up 1 while the part is running, else 0.\n'
    b'# TYPE installation_part_up gauge\n'
    b'installation_part_up{part="capture"} 1\n'
    b'installation_part_up{part="odd\\"part\\\\"} 0\n'
    b'# HELP installation_device_up 1 while the device works, else 0.\n'
    b'# TYPE installation_device_up gauge\n'
    b'installation_device_up{device="camera"} 1\n'
    b'installation_device_up{device="controller"} 0\n'
)


@pytest.fixture
def utc(monkeypatch):
    monkeypatch.setenv("TZ", "UTC")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def recorded_board() -> StatusBoard:
    t = [100.0]
    b = StatusBoard(clock=lambda: t[0], wall=lambda: 1_700_000_000.0)
    t[0] = 112.5
    b.update(fps=29.97, clip="2024-06-03T10-00-00", regions=(1, 2), state="attract", open=True,
             library_clips=3, library_bytes=123456, time_to_playable=0.75)
    b.update(dropped_frames=3, frames_rendered=300)
    b.count("dropped_frames")
    b.count("clips_recorded")
    b.set_device("camera", "ok", "v4l2:/dev/video0")
    b.set_device("controller", "missing")
    b.set_part("capture", "running")
    b.record_restart("capture")
    b.set_part('odd"part\\', "failed")
    b.record_error("capture", 'camera "front" stalled <b>')
    return b


def test_status_and_metrics_are_byte_for_byte_what_they_were(utc):
    with StatusServer(recorded_board(), "127.0.0.1:0") as server:
        code, headers, body = call(server.url + "/status")
        assert (code, headers["Content-Type"], body) == (200, "application/json", STATUS_BEFORE)
        code, headers, body = call(server.url + "/metrics")
        assert code == 200 and body == METRICS_BEFORE
        assert headers["Content-Type"] == "text/plain; version=0.0.4; charset=utf-8"


@pytest.fixture
def guarded():
    """The server off loopback (every address), so a token is required; called on 127.0.0.1."""
    board = StatusBoard()
    with StatusServer(board, "0.0.0.0:0", token=TOKEN) as server:
        yield board, "http://127.0.0.1:%d" % server.address[1]


ROUTES = [("GET", "/status"), ("GET", "/metrics"), ("GET", "/page/state"),
          ("GET", "/preview.jpg"), ("POST", "/control/next"), ("POST", "/control/record"),
          ("POST", "/control/pause"), ("POST", "/control/resume"), ("POST", "/control/attract"),
          ("POST", "/clips/a/pin"), ("POST", "/clips/a/play"), ("GET", "/clips/a/thumb.jpg"),
          ("DELETE", "/clips/a")]


def test_off_loopback_every_route_but_the_empty_page_needs_the_token(guarded):
    board, url = guarded
    for method, path in ROUTES:
        code, headers, _ = call(url + path, method)
        assert code == 401, (method, path)
        assert headers["WWW-Authenticate"].startswith("Bearer")
        assert call(url + path, method, token="wrong-token-0123456789")[0] == 401
    # a cookie is never enough: another site's page can make the browser send one
    for cookie in (f"token={TOKEN}", f"Authorization=Bearer {TOKEN}"):
        assert call(url + "/control/next", "POST", raw=b"{}", headers={"Cookie": cookie})[0] == 401
    code, headers, page = call(url + "/")
    assert code == 200 and headers["Content-Type"].startswith("text/html")
    assert b'id="token-form"' in page and b"<script src=\"/page.js\"" in page
    assert "default-src 'self'" in headers["Content-Security-Policy"]  # no CDN, nothing inline
    assert call(url + "/page.js")[0] == 200 and call(url + "/page.css")[0] == 200
    assert call(url + "/page/state", token=TOKEN)[0] == 200


def test_actions_while_nothing_runs_them_are_503(guarded):
    _, url = guarded
    for path in ("/control/next", "/control/record", "/control/pause", "/clips/a/pin"):
        code, answer = call_json(url + path, "POST", {}, TOKEN)
        assert code == 503 and "not running" in answer["error"]
    code, answer = call_json(url + "/clips/a", "DELETE", None, TOKEN)
    assert code == 503


def test_bad_names_and_bodies_are_4xx_with_a_message(guarded):
    _, url = guarded
    for method, path in (("POST", "/clips/.hidden/pin"), ("DELETE", "/clips/..."),
                         ("POST", "/clips/%2Erecording-x/play"), ("DELETE", "/clips/a%2Fb")):
        code, answer = call_json(url + path, method, token=TOKEN)
        assert code == 400 and "not a clip name" in answer["error"], path
    code, _, body = call(url + "/control/attract", "POST", raw=b"on please", token=TOKEN)
    assert code == 400 and b"not JSON" in body
    code, _, body = call(url + "/control/attract", "POST", raw=b"[true]", token=TOKEN)
    assert code == 400 and b"JSON object" in body
    code, _, _ = call(url + "/control/next", "POST", raw=b"{" + b" " * 20_000 + b"}", token=TOKEN)
    assert code == 413
    code, answer = call_json(url + "/nothing/here", token=TOKEN)
    assert code == 404 and "/preview.jpg" in answer["endpoints"]
    assert call(url + "/control/next", "GET", token=TOKEN)[0] == 404


def test_clip_names_and_log_lines_never_reach_the_page_as_markup(guarded, tmp_path,
                                                                 fixture_clips):
    board, url = guarded
    seed_library(tmp_path / "library", {"<script>": fixture_clips["pendulum"]})
    board.set_info(library_root=str(tmp_path / "library"), ready=["<script>"])
    board.record_log_line('playing <img src=x onerror="alert(1)">')
    code, headers, body = call(url + "/page/state", token=TOKEN)
    assert code == 200 and headers["Content-Type"] == "application/json"
    assert headers["X-Content-Type-Options"] == "nosniff"
    assert b"<" not in body  # escaped as \u003c: inert even if something took it for HTML
    state = json.loads(body)
    assert [(c["name"], c["ready"], c["pinned"]) for c in state["library"]] == [
        ("<script>", True, False)]
    frames = len(load_clip(str(fixture_clips["pendulum"])).frames)
    assert state["library"][0]["duration"] == pytest.approx(frames / 30.0, abs=0.01)
    assert "fixture pendulum.avi" == state["library"][0]["source"]
    assert state["log"] == ['playing <img src=x onerror="alert(1)">']
    code, headers, jpeg = call(url + "/clips/%3Cscript%3E/thumb.jpg", token=TOKEN)
    assert code == 200 and headers["Content-Type"] == "image/jpeg"
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (120, 160, 3)
    assert call(url + "/clips/nope/thumb.jpg", token=TOKEN)[0] == 404


def test_a_clip_that_cannot_jump_as_asked_shows_why_in_the_clip_list(guarded, tmp_path,
                                                                      fixture_clips):
    board, url = guarded
    seed_library(tmp_path / "library", {"calm": fixture_clips["pendulum"],
                                        "slow": fixture_clips["dead_end"]})
    note = "this clip cannot jump less than 0.6 times a second (asked 0.25): its good jumps are few"
    board.set_info(library_root=str(tmp_path / "library"), ready=["calm", "slow"],
                   rate_notes={"slow": note})
    state = json.loads(call(url + "/page/state", token=TOKEN)[2])
    assert {c["name"]: c["note"] for c in state["library"]} == {"calm": None, "slow": note}


class Loop:
    """The main loop's side of the preview (PreviewTap's), on a thread: hands ``picture`` to
    the board whenever the board says somebody asked and it has not handed one over since."""

    def __init__(self, board: StatusBoard):
        self.board, self.picture, self.handed = board, None, 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.01):
            if self.picture is not None and self.board.preview_wanted() and not self.handed:
                self.board.set_preview(self.picture)
                self.handed += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def decoded(jpeg: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR).astype(int)


def test_the_preview_is_the_frame_the_loop_handed_over(monkeypatch):
    from installation.runtime.remote import board as board_module
    from installation.runtime.remote import web_routes
    monkeypatch.setattr(web_routes, "PREVIEW_WAIT_SECONDS", 0.3)  # the bound, when none comes
    clock = FakeClock()
    board = StatusBoard(clock=clock)
    with StatusServer(board, "127.0.0.1:0") as server:
        url = server.url
        assert not board.preview_wanted()
        code, answer = call_json(url + "/preview.jpg")  # nothing hands a picture over
        assert code == 503 and "no picture yet" in answer["error"]
        assert board.preview_wanted()  # asking makes the loop read the output back for a while
        red = np.zeros((60, 80, 3), np.uint8)
        red[:, 40:] = (0, 0, 255)  # right half red
        monkeypatch.setattr(web_routes, "PREVIEW_WAIT_SECONDS", 60.0)
        clock.now += board_module.PREVIEW_WATCHED_SECONDS + 1  # nobody watched since
        loop = Loop(board)
        try:
            loop.picture = red
            # the first ask with nobody watching waits for the loop's picture: one answer
            code, headers, jpeg = call(url + "/preview.jpg")
            assert (code, headers["Content-Type"], loop.handed) == (200, "image/jpeg", 1)
            assert decoded(jpeg).shape == (60, 80, 3) and np.abs(decoded(jpeg) - red).mean() < 8
            # watched again after a lapse: the red picture still on the board is old, the
            # answer is the loop's next one (the same picture at 1920x1440, scaled down)
            clock.now += board_module.PREVIEW_WATCHED_SECONDS + 1
            loop.picture, loop.handed = np.repeat(np.repeat(red[:, ::-1], 24, 0), 24, 1), 0
            code, _, jpeg = call(url + "/preview.jpg")
            big = decoded(jpeg)
            assert code == 200 and big.shape == (360, 480, 3)  # scaled down for a phone
            assert np.abs(big[::6, ::6] - red[:, ::-1]).mean() < 8  # the new one, not the old
            # while somebody watches, the picture there is answered at once
            code, _, again = call(url + "/preview.jpg")
            assert code == 200 and again == jpeg and loop.handed == 1
        finally:
            loop.close()


def test_a_full_action_queue_refuses_at_once():
    from installation.runtime.remote.web_actions import QUEUE_SIZE, ActionError, Controls
    controls = Controls()
    controls.attached = True
    waiting = [controls.submit("next") for _ in range(QUEUE_SIZE)]
    refused = controls.submit("next")
    with pytest.raises(ActionError, match="already waiting") as info:
        refused.result(timeout=0)
    assert info.value.status == 503 and not any(f.done() for f in waiting)
    controls.detach()  # the loop stopped: everyone waiting is answered
    assert all(isinstance(f.exception(timeout=0), ActionError) for f in waiting)


def test_retention_keeps_pinned_clips(tmp_path, fixture_clips):
    from types import SimpleNamespace

    from capture import ClipLibrary
    from installation.runtime.assemble import texture_settings
    from installation.runtime.gallery import Gallery
    from installation.runtime.library_keeper import LibraryKeeper
    from installation.runtime.parts.catalog import Catalog
    from installation.runtime.remote.web_actions import GalleryActions
    from runtime_helpers import gallery_config, some_parts

    cfg = gallery_config(tmp_path, "v4l2:0",
                         library=f'store = "{tmp_path / "library"}"\nmax_clips = 2')
    clip = {name: fixture_clips["dead_end"] for name in ("a", "b", "c")}
    seed_library(tmp_path / "library", clip)
    gallery = Gallery(cfg)
    library = ClipLibrary(str(cfg.library.store))
    actions = GalleryActions(gallery, gallery.board.controls, library.root)
    catalog = Catalog(library, texture_settings(cfg), (160, 120))
    gallery.parts = some_parts(library=library, actions=actions, catalog=catalog,
                               keeper=LibraryKeeper(library, catalog, gallery.pond,
                                                    cfg.library.max_clips,
                                                    cfg.library.max_bytes))
    future = gallery.board.controls.submit("pin", name="a")
    actions.run_pending(0.0)
    assert future.result(timeout=0) == {"clip": "a", "pinned": True}
    gallery.show = SimpleNamespace(clip_id="c")
    newest = seed_library(tmp_path / "library", {"d": fixture_clips["dead_end"]}).get("d")
    gallery.on_recorded(newest)
    # over the limit of 2: b goes; a is pinned, c on screen and d just recorded stay
    assert sorted(library.names()) == ["a", "c", "d"]
