"""The technician's page and OSC against the real installation, headless on a replayed camera:
the page in headless Chromium (the token prompt, the clip on screen, the preview, a button),
and every action over HTTP and OSC changing what the gallery does."""
from __future__ import annotations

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


def element_text(driver, element_id: str) -> str:
    return driver.find_element("id", element_id).text


# --- must show: the page in headless Chromium ---------------------------------------------------

def test_the_page_asks_for_the_token_then_shows_the_clip_on_screen(running, browser):
    from selenium.webdriver.support.ui import WebDriverWait
    browser.get(running.url + "/")
    wait = WebDriverWait(browser, 60, poll_frequency=0.2)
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
    # a clip named <script> is text on the page, never markup
    labels = [e.text for e in browser.find_elements("css selector", "#library .clip-name")]
    assert any(label.startswith("<script>") for label in labels)
    assert browser.execute_script("return document.querySelectorAll('main script').length") == 0
    assert "capture" in element_text(browser, "parts") and "fps" not in element_text(browser, "fps")
    assert '"osc"' in element_text(browser, "config")


def test_the_preview_on_the_page_updates(running, browser):
    from selenium.webdriver.support.ui import WebDriverWait
    wait = WebDriverWait(browser, 60, poll_frequency=0.2)
    img = browser.find_element("id", "preview")
    first = wait.until(lambda d: img.get_attribute("data-count") and
                       img.get_property("naturalWidth") > 0 and img.get_attribute("src"))
    count = int(img.get_attribute("data-count"))
    wait.until(lambda d: int(img.get_attribute("data-count")) >= count + 2
               and img.get_attribute("src") != first)
    assert img.get_property("naturalWidth") == 160  # the output's size, under the preview cap


def test_a_button_on_the_page_changes_the_clip_on_screen(running, browser):
    from selenium.webdriver.support.ui import WebDriverWait
    wait = WebDriverWait(browser, 60, poll_frequency=0.2)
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
    played = list(running.frames)
    steps = {(a[1][0], b[1][0]) for a, b in zip(played, played[1:])
             if a[0] == b[0] and a[1] and b[1]}
    for region, frm, to in jumps:
        assert region == 0 and to != frm + 1
        assert (frm, to) in steps, f"/vt/jump {frm} {to} is not a step the picture took"
    clips = [args[0] for args in osc_target.of("/vt/clip")]
    assert len(clips) >= 3 and set(clips) <= set(CLIPS)
