"""The technician's page and OSC against the real installation, headless on a replayed camera:
the page in headless Chromium (the token prompt, the clip on screen, the preview, a button),
and every action over HTTP and OSC changing what the gallery does."""
from __future__ import annotations

import json
import socket
import time

import cv2
import numpy as np
import pytest
from pythonosc.udp_client import SimpleUDPClient

from web_helpers import TOKEN, OscReceiver, RunningGallery, call, call_json, wait_for

# the gallery's camera, analysis and display run on their own threads on the wall clock
pytestmark = pytest.mark.realtime

CLIPS = ("first", "second", "<script>")


@pytest.fixture(scope="module")
def osc_target():
    receiver = OscReceiver()
    yield receiver
    receiver.close()


@pytest.fixture(scope="module")
def running(tmp_path_factory, fixture_clips, osc_target):
    tmp = tmp_path_factory.mktemp("web")
    g = RunningGallery(tmp, fixture_clips["back_and_forth"],
                       dict(zip(CLIPS, (fixture_clips["pendulum"], fixture_clips["two_pendulums"],
                                        fixture_clips["dead_end"]))), osc_target.target)
    try:
        wait_for(lambda: all(c["ready"] for c in state(g)["library"]) and g.status()["clip"],
                 120, what="the library's three clips to be prepared")
        yield g
    finally:
        g.stop()


def state(g: RunningGallery) -> dict:
    code, answer = call_json(g.url + "/page/state", token=TOKEN)
    assert code == 200, answer
    return answer


def act(g: RunningGallery, path: str, body: object = None, method: str = "POST"):
    return call_json(g.url + path, method, {} if body is None and method == "POST" else body,
                     TOKEN)


def preview(g: RunningGallery) -> np.ndarray:
    """The next /preview.jpg there is (the first ask may find none yet), decoded."""
    def fetch():
        code, headers, jpeg = call(g.url + "/preview.jpg", token=TOKEN)
        if code != 200:
            return None
        assert headers["Content-Type"] == "image/jpeg"
        return [cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)]
    return wait_for(fetch, 30, what="a preview picture")[0]


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=800,1600"):
        options.add_argument(arg)
    options.binary_location = "/usr/bin/chromium"
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def page_wait(driver):
    """A wait on the page that reads again where an element it read was replaced meanwhile
    (the page rebuilds its clip list with every poll)."""
    from selenium.common.exceptions import StaleElementReferenceException
    from selenium.webdriver.support.ui import WebDriverWait
    return WebDriverWait(driver, 60, poll_frequency=0.2,
                         ignored_exceptions=(StaleElementReferenceException,))


def element_text(driver, element_id: str) -> str:
    return driver.find_element("id", element_id).text


def positive(text: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        return None
    return value if value > 0 else None


# --- must show: the page in headless Chromium ---------------------------------------------------

def test_the_page_asks_for_the_token_then_shows_the_clip_on_screen(running, browser):
    browser.get(running.url + "/")
    wait = page_wait(browser)
    form = wait.until(lambda d: d.find_element("id", "token-form").is_displayed()
                      and d.find_element("id", "token-form"))
    assert not browser.find_element("id", "main").is_displayed()  # nothing shown without it
    browser.find_element("id", "token").send_keys(TOKEN)
    browser.find_element("id", "token-save").click()
    wait.until(lambda d: d.find_element("id", "main").is_displayed())
    assert not form.is_displayed()
    on_screen = running.status()["clip"]
    wait.until(lambda d: element_text(d, "clip") == running.status()["clip"])
    assert element_text(browser, "clip") in CLIPS and on_screen in CLIPS
    names = wait.until(lambda d: [e.get_attribute("data-clip") for e in
                                  d.find_elements("css selector", "#library li")] or None)
    assert sorted(names) == sorted(CLIPS)
    # a clip named <script> is text on the page, never markup (read in a wait: the page
    # rebuilds the list every second, and an element read as it goes is stale)
    labels = wait.until(lambda d: [e.text for e in
                                   d.find_elements("css selector", "#library .clip-name")])
    assert any(label.startswith("<script>") for label in labels)
    assert browser.execute_script("return document.querySelectorAll('main script').length") == 0
    wait.until(lambda d: "part capture" in element_text(d, "parts"))
    fps = wait.until(lambda d: positive(element_text(d, "fps")))
    assert fps <= 31.0  # the 30 fps display, as measured (the first report says 0)
    assert json.loads(element_text(browser, "config"))["osc"]["send"] == [running.cfg.osc.send[0]]


def test_the_preview_on_the_page_updates(running, browser):
    wait = page_wait(browser)
    img = browser.find_element("id", "preview")
    first = wait.until(lambda d: img.get_attribute("data-count") and
                       img.get_property("naturalWidth") > 0 and img.get_attribute("src"))
    count = int(img.get_attribute("data-count"))
    wait.until(lambda d: int(img.get_attribute("data-count")) >= count + 2
               and img.get_attribute("src") != first)
    assert img.get_property("naturalWidth") == 160  # the output's size, under the preview cap


def test_a_button_on_the_page_changes_the_clip_on_screen(running, browser):
    wait = page_wait(browser)
    before = running.status()["clip"]
    browser.find_element("css selector", 'button[data-action="next"]').click()
    wait.until(lambda d: running.status()["clip"] != before)
    wait.until(lambda d: element_text(d, "clip") == running.status()["clip"])
    assert element_text(browser, "message").startswith("done")


# --- must show: over HTTP and OSC -----------------------------------------------------------------

def test_the_preview_decodes_and_changes_over_two_seconds(running):
    first = preview(running)
    assert first.shape == (120, 160, 3) and first.std() > 5  # a picture, not a blank
    time.sleep(2.0)  # what the must-show list asks: the picture of two seconds later
    later = preview(running)
    assert np.abs(later.astype(int) - first.astype(int)).mean() > 1.0


def test_post_next_changes_the_clip_in_status(running):
    before = running.status()["clip"]
    code, answer = act(running, "/control/next")
    assert code == 200 and answer["ok"] and answer["clip"] != before
    assert running.status()["clip"] == answer["clip"]


def test_off_loopback_an_action_without_the_token_is_401(running):
    before = running.status()["clip"]
    code, _, _ = call(running.url + "/control/next", "POST", raw=b"{}")
    assert code == 401
    assert running.status()["clip"] == before


def test_osc_next_changes_the_clip(running):
    before = running.status()["clip"]
    host, port = running.osc_address()
    SimpleUDPClient(host, port).send_message("/vt/next", [])
    wait_for(lambda: running.status()["clip"] != before, 30, what="/vt/next to change the clip")


def test_osc_jumps_arrive_at_the_send_target_as_the_picture_jumps(running, osc_target):
    jumps = wait_for(lambda: len(osc_target.of("/vt/jump")) >= 3 and osc_target.of("/vt/jump"),
                     60, what="three /vt/jump messages")
    # a jump is sent as its frame is stepped, before that frame is drawn and recorded here:
    # two more recorded frames and every jump received above is in the list
    seen = len(running.frames)
    wait_for(lambda: len(running.frames) >= seen + 2, 30, what="two more frames drawn")
    played = list(running.frames)
    steps = {(a[1][0], b[1][0]) for a, b in zip(played, played[1:])
             if a[0] == b[0] and a[1] and b[1]}
    for region, frm, to in jumps:
        assert region == 0 and to != frm + 1
        assert (frm, to) in steps, f"/vt/jump {frm} {to} is not a step the picture took"
    clips = [args[0] for args in osc_target.of("/vt/clip")]
    assert len(clips) >= 3 and set(clips) <= set(CLIPS)


# --- every action against the running gallery ---------------------------------------------------

def frames_since(g: RunningGallery, start: int) -> list[tuple[str | None, tuple[int, ...]]]:
    return g.frames[start:]


def test_pause_holds_the_frame_until_resume(running):
    code, answer = act(running, "/control/pause")
    assert (code, answer) == (200, {"ok": True, "paused": True})
    code, answer = act(running, "/control/pause")
    assert code == 409 and answer["error"] == "already paused"
    start = len(running.frames)
    wait_for(lambda: len(running.frames) > start + 20, 60, what="20 frames while paused")
    held = frames_since(running, start)
    assert len(set(held)) == 1  # the same clip and frame, frame after frame
    assert state(running)["paused"] is True
    assert act(running, "/control/resume") == (200, {"ok": True, "paused": False})
    assert act(running, "/control/resume")[0] == 409
    start = len(running.frames)
    wait_for(lambda: len(set(frames_since(running, start))) > 5, 60, what="playback to go on")


def test_attract_off_and_on(running):
    for bad in ({}, {"on": "yes"}, {"on": 1}):
        code, answer = act(running, "/control/attract", bad)
        assert code == 400 and "attract takes" in answer["error"]
    assert act(running, "/control/attract", {"on": False}) == (200, {"ok": True, "attract": False})
    wait_for(lambda: state(running)["attract"] is False, 30, what="the page to say attract off")
    assert running.gallery.attract is False
    assert act(running, "/control/attract", {"on": True}) == (200, {"ok": True, "attract": True})


def test_play_now_and_its_refusals(running):
    code, answer = act(running, "/clips/second/play")
    assert code == 200 and answer["clip"] == "second" and running.status()["clip"] == "second"
    for _ in range(4):  # next is always another clip, whatever put this one on screen
        before = running.status()["clip"]
        assert act(running, "/control/next")[1]["clip"] != before
    code, answer = act(running, "/clips/nothing-like-it/play")
    assert code == 404 and "no clip named 'nothing-like-it'" in answer["error"]


def test_a_pinned_clip_is_kept_and_cannot_be_deleted(running):
    assert act(running, "/clips/first/pin") == (200, {"ok": True, "clip": "first", "pinned": True})
    pins = running.cfg.library.store / ".pinned.json"
    assert json.loads(pins.read_text()) == ["first"]
    wait_for(lambda: [c["pinned"] for c in state(running)["library"] if c["name"] == "first"]
             == [True], 30, what="the page to show the pin")
    code, answer = act(running, "/clips/first", None, "DELETE")
    assert code == 409 and "pinned" in answer["error"]
    assert (running.cfg.library.store / "first").is_dir()
    assert act(running, "/clips/first/pin", {"on": False})[1]["pinned"] is False
    assert json.loads(pins.read_text()) == []
    assert act(running, "/clips/nothing-like-it/pin")[0] == 404
    assert act(running, "/clips/first/pin", {"on": "please"})[0] == 400


def test_deleting_the_clip_on_screen_moves_on_first(running):
    assert act(running, "/clips/%3Cscript%3E/play")[1]["clip"] == "<script>"
    errors_before = running.status()["errors_total"]
    start = len(running.frames)
    code, answer = act(running, "/clips/%3Cscript%3E", None, "DELETE")
    assert code == 200 and answer["deleted"] == "<script>"
    assert answer["clip"] in ("first", "second")
    assert not (running.cfg.library.store / "<script>").exists()
    answered = len(running.frames)
    wait_for(lambda: len(running.frames) > answered + 30, 60, what="30 frames after the delete")
    shown = [clip for clip, _ in frames_since(running, start)]
    # a cut from the clip to the next, never a frame of nothing, and never the clip again
    assert None not in shown and "<script>" not in shown[answered - start:]
    assert running.status()["errors_total"] == errors_before  # no playback error either
    assert act(running, "/clips/%3Cscript%3E", None, "DELETE")[0] == 404
    wait_for(lambda: "<script>" not in [c["name"] for c in state(running)["library"]], 30,
             what="the page's library to lose the clip")


def test_record_now_and_the_osc_recording_and_visitor_messages(running, osc_target):
    code, answer = act(running, "/control/record")
    assert (code, answer) == (200, {"ok": True, "recording": True})
    wait_for(lambda: running.gallery.parts.camera.recording, 60, what="the recording to start")
    code, answer = act(running, "/control/record")
    if running.gallery.parts.camera.recording:  # a 2 s recording may be over by now on a slow day
        assert code == 409 and answer["error"] == "a recording is already running"
    wait_for(lambda: [1] in osc_target.of("/vt/recording") and
             osc_target.of("/vt/recording")[-1] == [0], 60, what="/vt/recording 1 then 0")
    wait_for(lambda: [1] in osc_target.of("/vt/visitor"), 60, what="/vt/visitor 1")
    assert osc_target.of("/vt/recording")[:2] == [[1], [0]]
    wait_for(lambda: running.status()["counters"]["clips_recorded"] == 1, 60,
             what="the recording in the library")


def test_malformed_and_unknown_osc_is_counted_and_ignored(running):
    host, port = running.osc_address()
    before = state(running)["osc"]
    client = SimpleUDPClient(host, port)
    client.send_message("/vt/stick", [2.0, 0.0])  # out of range
    client.send_message("/vt/attract", ["yes"])
    client.send_message("/vt/nothing", [1])
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        raw.sendto(b"not osc at all", (host, port))
    after = wait_for(lambda: (s := state(running)["osc"])["malformed"] >= before["malformed"] + 3
                     and s, 30, what="the malformed messages to be counted")
    assert after["unknown"] == before["unknown"] + 1
    assert running.gallery.attract is True and running.failure is None


def test_the_osc_stick_takes_over_as_a_visitor_would(running):
    host, port = running.osc_address()
    client = SimpleUDPClient(host, port)
    wait_for(lambda: running.status()["state"] == "attract", 60, what="attract mode")

    def steering_seen():
        client.send_message("/vt/stick", [1.0, 0.0])  # held right, message after message
        return running.status()["state"] == "visitor"

    wait_for(steering_seen, 60, every=0.05, what="the OSC stick to count as a visitor")
    # the messages stop: after attract.idle_seconds (1 s here) nobody is at the controls
    wait_for(lambda: running.status()["state"] == "attract", 60, what="attract mode again")
