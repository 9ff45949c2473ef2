"""``/control/next`` and OSC's ``/vt/next`` while no other clip is ready (issue 25): a 409 that
says so, and a log line for OSC, where they answered "done" and changed nothing. The gallery
runs for real on a clock that counts frames drawn (30 a second, unpaced), its status server on
loopback; the technician's request goes from a thread while the loop turns."""
from __future__ import annotations

import logging
import threading

from pythonosc.udp_client import SimpleUDPClient

from installation.commands import demo
from installation.runtime.gallery import OPENING, Gallery
from installation.runtime.remote.board import StatusBoard
from installation.runtime.remote.web_actions import NO_OTHER_CLIP
from installation.runtime.remote.web_server import StatusServer
from runtime_helpers import gallery_config
from web_helpers import call_json, seed_library


def run_until_answered(cfg, opening: str | None, wanted_clip: str, osc_said):
    """Run the gallery until ``wanted_clip`` is on screen, then ask for the next clip over HTTP
    and OSC, until both are answered (``osc_said()``); returns (the HTTP answer, the clips on
    screen frame by frame). The run's own bound is 18,000 frames."""
    board = StatusBoard()
    shown: list[str | None] = []
    answer: list[tuple[int, dict]] = []
    asking: list[threading.Thread] = []
    holder: list[Gallery] = []

    def ask(g: Gallery) -> None:
        answer.append(call_json(server.url + "/control/next", "POST", {}))
        SimpleUDPClient(*g.parts.osc.input.address).send_message("/vt/next", [])

    def watch(g: Gallery) -> None:
        shown.append(g.show and g.show.clip_id)
        if shown[-1] == wanted_clip and not asking:
            asking.append(threading.Thread(target=ask, args=(g,), daemon=True))
            asking[0].start()
        if answer and osc_said():
            g.stop_requested.set()

    with StatusServer(board, "127.0.0.1:0") as server:
        gallery = Gallery(cfg, seconds=600.0, board=board, pace=False, camera_pace=True,
                          opening=opening, on_frame=watch,
                          clock=lambda: holder[0].frames_drawn / 30.0 if holder else 0.0)
        holder.append(gallery)
        assert gallery.run() == 0
    assert answer, "the request was never answered"
    return answer[0], shown


def config(tmp_path, fixture_clips):
    """Recordings only from the controller's button, and there is none: no visitor clip."""
    return gallery_config(tmp_path, f"replay:{fixture_clips['pendulum']}",
                          recording='seconds = 2\ntrigger = "button"',
                          osc='listen = "127.0.0.1:0"')


def refused_over_osc(caplog) -> bool:
    return f"OSC /vt/next refused: {NO_OTHER_CLIP}" in caplog.messages


def test_next_while_the_opening_plays_and_no_library_clip_is_ready_is_409(tmp_path,
                                                                           fixture_clips, caplog):
    caplog.set_level(logging.INFO, "installation")
    with demo.bundled_clip() as tree:
        (code, body), shown = run_until_answered(config(tmp_path, fixture_clips), str(tree),
                                                 OPENING, lambda: refused_over_osc(caplog))
    assert (code, body) == (409, {"error": NO_OTHER_CLIP})
    assert set(shown) == {OPENING}  # and the picture went on as it was
    assert refused_over_osc(caplog)


def test_next_while_the_only_prepared_clip_plays_is_409(tmp_path, fixture_clips, caplog):
    caplog.set_level(logging.INFO, "installation")
    seed_library(tmp_path / "library", {"only": fixture_clips["pendulum"]})
    (code, body), shown = run_until_answered(config(tmp_path, fixture_clips), None, "only",
                                             lambda: refused_over_osc(caplog))
    assert (code, body) == (409, {"error": NO_OTHER_CLIP})
    assert shown[-1] == "only" and refused_over_osc(caplog)
