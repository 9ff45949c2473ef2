"""Recorded report streams through the same path as a device: replay, hot-plug, unplug/replug.

The player replaces the hidapi device object, so these tests run the real discovery, decoding,
normalising and hot-plug code; a fake hidapi backend module also stands in for ``hidraw``.
"""
from __future__ import annotations

import json
import types
from pathlib import Path

import pytest

from helpers import wait_for
from installation.controllers import (
    ControllerInput,
    ControllerReplaySource,
    ControllerSpecError,
    ControlState,
    HidapiSource,
    ManualClock,
    Recording,
    RecordingError,
    ReportPlayer,
    SteeringMapper,
    find_controllers,
    open_controller,
)
from installation.controllers.hidapi import FallbackSource
from installation.controllers.parser import parse_descriptor

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "controllers"
RIGHT_LEFT = FIXTURES / "ds4_right_left.jsonl"
BUTTONS = FIXTURES / "ds4_buttons_trigger.jsonl"


def _samples(spec_file, fps=60.0, seconds=8.0, unplug=()):
    clock = ManualClock()
    ctl = open_controller(f"replay:{spec_file}", clock=clock, unplug=unplug)
    out = []
    for k in range(int(seconds * fps) + 1):
        clock.set(k / fps)
        out.append((k / fps, ctl.poll()))
    return out, ctl


def test_fixture_format_and_generator_is_deterministic(tmp_path):
    lines = RIGHT_LEFT.read_text().splitlines()
    head = json.loads(lines[0])
    assert set(head) == {"descriptor", "vendor_id", "product_id", "product"}
    assert (head["vendor_id"], head["product_id"]) == (0x054C, 0x05C4)
    first = json.loads(lines[1])
    assert set(first) == {"t", "report"} and first["t"] == 0.0
    import make_controller_fixtures as gen
    gen.main(["x", str(tmp_path)])
    for name in gen.FIXTURES:
        assert (tmp_path / name).read_bytes() == (FIXTURES / name).read_bytes(), name
    real = bytes.fromhex((FIXTURES / "ds4_usb.rdesc").read_text())  # a real DS4's descriptor
    assert gen.ds4_descriptor() == real


def test_replay_right_then_left_then_centre():
    samples, ctl = _samples(RIGHT_LEFT, fps=30)
    mapper = SteeringMapper()
    for t, state in samples:
        v = mapper.update(state).vector
        if t < 0.5 or t > 6.6:
            assert v is None, t
        elif 0.6 < t < 3.5:
            assert v is not None and v[0] > 0.9 and abs(v[1]) < 0.05, t
        elif 3.6 < t < 6.5:
            assert v is not None and v[0] < -0.9 and abs(v[1]) < 0.05, t
    assert [e.kind for e in ctl.drain_events()] == ["connect"]


def test_unplug_and_replug_change_nothing_but_the_neutral_interval():
    fps = 60.0
    base, _ = _samples(RIGHT_LEFT, fps)
    cut, ctl = _samples(RIGHT_LEFT, fps, unplug=[(2.0, 2.6)])
    events = ctl.drain_events()
    assert [e.kind for e in events] == ["connect", "disconnect", "connect"]
    back = events[2].t
    assert 2.6 <= back <= 2.6 + 2.0, "replugged controller must work again within 2 s"
    assert back <= 2.6 + 0.5 + 1 / fps + 1e-9       # one re-scan interval in fact
    first_report_after = back + 1 / 50 + 1 / fps    # next report of the 50 Hz stream
    for (t, a), (_, b) in zip(base, cut):
        if t < 2.0 or t > first_report_after:
            assert a == b, t
        elif t < 2.6:
            assert b == ControlState.neutral(), t


def test_device_object_that_raises_mid_read(tmp_path):
    """hidapi raises OSError on unplug at the lowest level; that must become a disconnect."""
    clock = ManualClock()
    source = ControllerReplaySource(RIGHT_LEFT, clock)

    class Flaky(ReportPlayer):
        reads = 0

        def read(self, max_length=64, timeout_ms=0):
            Flaky.reads += 1
            if Flaky.reads == 20:
                raise OSError("read error")
            return super().read(max_length, timeout_ms)

    source.open = lambda info: Flaky(source.recording, clock)       # type: ignore[method-assign]
    ctl = ControllerInput(source, clock=clock)
    kinds = []
    for k in range(60):                  # 1.0 .. 3.0 s: stick right all along
        clock.set(1.0 + k / 30)
        ctl.poll()
        kinds += [e.kind for e in ctl.drain_events()]
    assert kinds == ["connect", "disconnect", "connect"]
    assert ctl.state.connected and ctl.state.axis("X") > 0.9


def test_fake_hidraw_backend_hotplug_and_usage_page_zero():
    """A fake ``hidraw`` module: enumerate() lists the device with usage page 0 (as the hidraw
    backend can), so discovery reads the descriptor; the device vanishes and comes back."""
    clock = ManualClock()
    rec = Recording.load(RIGHT_LEFT)
    present = {"yes": True}

    class FakeDevice(ReportPlayer):
        def __init__(self):
            self._opened = False

        def open_path(self, path):
            if not present["yes"] or path != b"/dev/hidraw7":
                raise OSError("open failed")
            ReportPlayer.__init__(self, rec, clock, unplugged=lambda t: not present["yes"])

    def enumerate_(vid=0, pid=0):
        if not present["yes"]:
            return []
        return [{"path": b"/dev/hidraw1", "vendor_id": 1, "product_id": 2, "usage_page": 1,
                 "usage": 6, "product_string": "Keyboard"},
                {"path": b"/dev/hidraw7", "vendor_id": 0x054C, "product_id": 0x05C4,
                 "usage_page": 0, "usage": 0, "product_string": "Wireless Controller",
                 "interface_number": 3}]

    backend = types.SimpleNamespace(__name__="hidraw", enumerate=enumerate_, device=FakeDevice)
    source = HidapiSource(backend)
    found = find_controllers(source)
    assert [(i.path, i.usage_page, i.usage) for i in found] == [(b"/dev/hidraw7", 1, 5)]
    ctl = ControllerInput(source, clock=clock)
    clock.set(1.0)
    assert ctl.poll().connected and ctl.state.axis("X") > 0.9
    present["yes"] = False
    clock.set(1.1)
    assert ctl.poll() == ControlState.neutral()
    for k in range(1, 10):
        clock.set(1.1 + k * 0.1)
        ctl.poll()
    assert not ctl.state.connected
    present["yes"] = True
    t_back = clock()
    while not ctl.state.connected and clock() < t_back + 2.0:
        clock.advance(0.05)
        ctl.poll()
    assert ctl.state.connected and clock() - t_back <= 0.55


@pytest.mark.realtime  # the reader thread plays the recording on the wall clock
def test_threaded_replay_in_real_time(tmp_path):
    rec = Recording.load(RIGHT_LEFT)
    rec.reports = [(t, r) for t, r in rec.reports if 0.5 < t < 1.5]
    rec.reports = [(round(t - 0.5, 6), r) for t, r in rec.reports]      # stick right from 0 s
    path = tmp_path / "right.jsonl"
    rec.save(path)
    ctl = open_controller(f"replay:{path}", threaded=True, unplug=[(0.3, 0.45)])
    try:
        seen = []

        def replugged_and_pushed() -> bool:  # about 0.5 s of recording
            seen.extend(e.kind for e in ctl.drain_events())
            return seen == ["connect", "disconnect", "connect"] and ctl.state.axis("X") > 0.9
        wait_for(replugged_and_pushed, seconds=10, every=0.01, what="the replug and the push")
        assert seen == ["connect", "disconnect", "connect"]
        assert ctl.poll().axis("X") > 0.9
    finally:
        ctl.close()


def test_loop_replays_again():
    clock = ManualClock()
    ctl = open_controller(f"replay:{RIGHT_LEFT}", clock=clock, loop=True)
    clock.set(8.0 + 0.02 + 2.0)          # second pass, stick right
    ctl.poll()
    assert ctl.state.axis("X") > 0.9
    clock.set(2 * (8.0 + 0.02) + 5.0)   # third pass, stick left
    ctl.poll()
    assert ctl.state.axis("X") < -0.9


@pytest.mark.realtime  # "auto" scans the real HID devices on the wall clock
def test_none_auto_and_bad_specs():
    for spec in (None, "none", "NONE"):
        ctl = open_controller(spec)
        assert ctl.poll() == ControlState.neutral()
    ctl = open_controller("auto")            # no controller on a test machine: neutral
    try:
        assert isinstance(ctl.poll(), ControlState)
    finally:
        ctl.close()
    with pytest.raises(ControllerSpecError):
        open_controller("joystick9")
    with pytest.raises(ValueError):
        open_controller("replay:/nonexistent/file.jsonl")


def test_bad_recordings(tmp_path):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 0, "report": "01"}\n')
    with pytest.raises(RecordingError):
        Recording.load(bad)
    bad.write_text('{"descriptor": "0501"}\n{"t": 1, "report": "01"}\n{"t": 0.5, "report": "01"}\n')
    with pytest.raises(RecordingError, match="backwards"):
        Recording.load(bad)
    bad.write_text('{"descriptor": "0501"}\n{"t": 1, "report": "zz"}\n')
    with pytest.raises(RecordingError):
        Recording.load(bad)


def test_recording_roundtrip(tmp_path):
    rec = Recording.load(BUTTONS)
    rec.save(tmp_path / "copy.jsonl")
    again = Recording.load(tmp_path / "copy.jsonl")
    assert again.reports == rec.reports and again.descriptor == rec.descriptor
    desc = parse_descriptor(rec.descriptor)
    assert desc.decode(rec.reports[0][1])["Hat switch"] == 8


def test_auto_falls_back_to_libusb_when_hidraw_sees_no_controller():
    """hidraw lists only a keyboard (its controller node unreadable): the libusb backend's
    listing is used, and the device opens through the backend that listed it."""
    opened = []

    def backend(name, devices):
        class Dev:
            def open_path(self, path):
                opened.append((name, path))

        return HidapiSource(types.SimpleNamespace(__name__=name, device=Dev,
                                                  enumerate=lambda vid=0, pid=0: devices))

    keyboard = {"path": b"/dev/hidraw1", "usage_page": 1, "usage": 6, "product_string": "Kbd"}
    pad = {"path": b"1-2:1.0", "vendor_id": 0x054C, "product_id": 0x05C4, "usage_page": 1,
           "usage": 5, "product_string": "Wireless Controller"}
    source = FallbackSource([backend("hidraw", [keyboard]), backend("hid", [pad])])
    found = find_controllers(source)
    assert [i.path for i in found] == [b"1-2:1.0"]
    source.open(found[0])
    assert opened == [("hid", b"1-2:1.0")]
    both = FallbackSource([backend("hidraw", [keyboard, dict(pad, path=b"/dev/hidraw7")]),
                           backend("hid", [pad])])
    assert [i.path for i in find_controllers(both)] == [b"/dev/hidraw7"]  # hidraw preferred


@pytest.mark.realtime  # reader threads and their heartbeat run on the wall clock
def test_a_hung_reader_thread_is_noticed_and_replaced():
    """The first device's read hangs (a driver stuck in a call): the input reports a stall,
    and after restart() a new thread reads the controller again, without closing the hung
    device under its read."""
    import threading

    from installation.controllers.recording import RealTimeClock

    rec = Recording.load(RIGHT_LEFT)
    release, opened = threading.Event(), []
    clock = RealTimeClock()

    class Device(ReportPlayer):
        def __init__(self):
            pass

        def open_path(self, path):
            opened.append(path)
            ReportPlayer.__init__(self, rec, clock, loop=True)

        def read(self, max_length=64, timeout_ms=0):
            if len(opened) == 1:
                release.wait()  # hangs until the test ends
            return ReportPlayer.read(self, max_length, timeout_ms)

    pad = {"path": b"/dev/hidraw7", "vendor_id": 0x054C, "product_id": 0x05C4,
           "usage_page": 1, "usage": 5, "product_string": "Wireless Controller"}
    source = HidapiSource(types.SimpleNamespace(__name__="hidraw", device=Device,
                                                enumerate=lambda vid=0, pid=0: [pad]))
    ctl = ControllerInput(source).start()
    try:
        wait_for(lambda: ctl.stalled(0.3), seconds=10, every=0.05, what="the hung read noticed")
        ctl.restart()
        wait_for(lambda: len(opened) == 2 and ctl.reports_read > 10, seconds=10, every=0.05,
                 what="the new reader to read")
        assert not ctl.stalled(0.3) and ctl.connected is not None
    finally:
        release.set()
        ctl.close()


def test_auto_returns_while_the_device_scan_is_still_running(monkeypatch):
    """``auto`` scans in the input's own thread: opening never waits for a device to appear,
    even when listing the devices hangs (a busy USB stack)."""
    import threading

    from installation.controllers import opening
    listing, release = threading.Event(), threading.Event()

    class HangingScan:
        name = "hidraw"

        def enumerate(self):
            listing.set()
            release.wait()
            return []

    monkeypatch.setattr(opening, "auto_source", HangingScan)
    ctl = open_controller("auto")
    try:
        assert ctl.poll() == ControlState.neutral()
        assert listing.wait(30)  # the scan has started, and open_controller has returned
    finally:
        release.set()
        ctl.close()
