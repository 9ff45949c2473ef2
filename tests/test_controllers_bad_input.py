"""A controller (or a recording of one) can send any bytes: what its descriptor may declare is
bounded, the rest is refused with one line, and a missing or bad recording never stops the
installation."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from helpers import ROOT, run_cli
from installation.controllers import (
    ControllerInput,
    DeviceInfo,
    ManualClock,
    Recording,
    RecordingError,
    open_controller,
)
from installation.controllers.descriptor import DescriptorError
from installation.controllers.parser import MAX_DESCRIPTOR_BYTES, parse_descriptor

FIXTURES = ROOT / "fixtures" / "controllers"
DS4 = bytes.fromhex((FIXTURES / "ds4_usb.rdesc").read_text())
GAMEPAD = "05010905a101"  # Usage Page (Generic Desktop), Usage (Game Pad), Collection (App)

# Each is a descriptor of a few bytes that, expanded as declared, means billions of fields
BOMBS = {
    "Report Count": GAMEPAD + "7501" "97ffffff7f" "0509190129ff" "8102" "c0",
    "usage range": GAMEPAD + "750895ff" "1901" "2bffffff7f" "8100" "c0",
    "Report Size": GAMEPAD + "77ffffff7f" "9501" "0930" "8102" "c0",
}


def test_real_descriptor_parses_within_the_bounds():
    d = parse_descriptor(DS4)
    assert d.input_reports[1].size == 64 and len(d.input_reports[1].fields) > 20


@pytest.mark.parametrize("name", ["Report Count", "usage range", "Report Size"])
def test_declared_billions_are_refused(name):
    with pytest.raises(DescriptorError, match=name):
        parse_descriptor(bytes.fromhex(BOMBS[name]))


def test_a_report_longer_than_a_hid_report_is_refused():
    # 8 items of 12288 x 2 bits: each item is allowed, together they pass 16 KiB
    item = "7502" "960030" "0930" "8102"
    with pytest.raises(DescriptorError, match="longer than 16384 bytes"):
        parse_descriptor(bytes.fromhex(GAMEPAD + item * 8 + "c0"))


def test_too_many_fields_in_all_are_refused():
    # 255 report ids of 12288 one-bit buttons each: every report is small, the sum is not
    items = "".join(f"85{rid:02x}7501960030" "0509190129ff" "8102" for rid in range(1, 256))
    with pytest.raises(DescriptorError, match="fields and usages in all"):
        parse_descriptor(bytes.fromhex(GAMEPAD + items + "c0"))


def test_an_oversized_descriptor_is_refused():
    with pytest.raises(DescriptorError, match=f"at most {MAX_DESCRIPTOR_BYTES}"):
        parse_descriptor(DS4 + b"\x00" * MAX_DESCRIPTOR_BYTES)


class BombDevice:
    """A hidapi device whose descriptor declares 2**31 fields."""

    def set_nonblocking(self, v):
        return 0

    def get_report_descriptor(self, max_length=4096):
        return list(bytes.fromhex(BOMBS["Report Count"]))

    def read(self, max_length, timeout_ms=0):
        return [1, 128, 128, 128, 128]

    def close(self):
        self.closed = True


class BombSource:
    name = "fake"

    def enumerate(self):
        return [DeviceInfo(b"/dev/hidraw9", 1, 2, "Bomb pad", usage_page=1, usage=5)]

    def open(self, info):
        return BombDevice()


def test_a_device_with_such_a_descriptor_is_skipped_and_input_stays_neutral(caplog):
    clock = ManualClock()
    ctl = ControllerInput(BombSource(), clock=clock)
    for k in range(4):
        clock.set(k * 0.6)  # each poll rescans and tries the device again
        state = ctl.poll()
        assert not state.connected and state.axes == {}
    assert ctl.connected is None
    refusals = [r.getMessage() for r in caplog.records if "Report Count" in r.getMessage()]
    assert len(refusals) == 1 and "/dev/hidraw9" in refusals[0]  # said once, not per rescan


def write_recording(path: Path, descriptor_hex: str, *lines: str) -> Path:
    path.write_text("\n".join([f'{{"descriptor": "{descriptor_hex}"}}', *lines]) + "\n")
    return path


def test_a_recording_with_such_a_descriptor_names_file_and_line(tmp_path):
    path = write_recording(tmp_path / "bomb.jsonl", BOMBS["usage range"],
                           '{"t": 0, "report": "00"}')
    with pytest.raises(RecordingError,
                       match=rf"^{path}:1: the report descriptor is refused: usage range"):
        Recording.load(path)


@pytest.mark.parametrize("descriptor", ["", GAMEPAD + "c0"])
def test_a_recording_whose_descriptor_has_no_input_is_refused(tmp_path, descriptor):
    """An empty descriptor (or a game pad that declares no control) was taken, and synth
    rendered unsteered without a word."""
    path = write_recording(tmp_path / "empty.jsonl", descriptor, '{"t": 0, "report": "00"}')
    with pytest.raises(RecordingError, match=f"^{path}:1: the report descriptor declares no "
                                             "input report"):
        Recording.load(path)


@pytest.mark.parametrize("line, number", [
    ('{"t": 0.1, "report": zz}', 3),
    ('{"t": 0.1}', 3),
    ('{"t": NaN, "report": "01"}', 3),
    ('{"t": 0.01, "report": "01"}', 3),  # goes backwards after 0.05
])
def test_a_bad_line_is_reported_at_its_own_line(tmp_path, line, number):
    path = write_recording(tmp_path / "r.jsonl", DS4.hex(), '{"t": 0.05, "report": "01"}', line)
    with pytest.raises(RecordingError) as exc:
        Recording.load(path)
    message = str(exc.value)
    assert message.startswith(f"{path}:{number}: ") and "line 1" not in message, message


def test_a_bad_first_line_is_line_one(tmp_path):
    path = tmp_path / "r.jsonl"
    path.write_text("not json\n")
    with pytest.raises(RecordingError, match=rf"^{path}:1: .*column 1"):
        Recording.load(path)


def test_synth_refuses_such_a_recording_in_one_line(tmp_path):
    path = write_recording(tmp_path / "bomb.jsonl", BOMBS["Report Count"],
                           '{"t": 0, "report": "00"}')
    res = run_cli("synth", str(ROOT / "fixtures" / "clips" / "pendulum.avi"), "--frames", "5",
                  "--controller", f"replay:{path}", timeout=120)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert f"{path}:1: the report descriptor is refused: Report Count" in lines[0]


@pytest.mark.parametrize("argv", [
    ["synth", str(ROOT / "fixtures" / "clips" / "pendulum.avi"), "--frames", "5"],
    ["motion", str(ROOT / "fixtures" / "mocap" / "mocapbank.bvh"), "--frames", "5"],
])
@pytest.mark.parametrize("device", ["/dev/hidraw-none", str(FIXTURES / "ds4_usb.rdesc")])
def test_an_offline_command_refuses_a_hidraw_path_that_is_no_device(argv, device):
    """A typo in the device, or a plain file: the command rendered unsteered without a word."""
    res = run_cli(*argv, "--controller", f"hidraw:{device}", timeout=120)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert lines[0].endswith(f"no HID device at {device}; run 'installation controllers' to "
                             "list them"), lines[0]


def test_a_missing_recording_is_waited_for(tmp_path):
    path = tmp_path / "later.jsonl"
    clock = ManualClock()
    ctl = open_controller(f"replay:{path}", clock=clock, wait_for_file=True)
    assert not ctl.poll().connected
    shutil.copy(FIXTURES / "ds4_right_left.jsonl", path)
    clock.set(1.0)  # the next rescan finds the file
    assert ctl.poll().connected
    with pytest.raises(RecordingError, match="cannot read"):  # offline use still refuses it
        open_controller(f"replay:{tmp_path / 'missing.jsonl'}")


def play_20_frames_unconnected(tmp_path, clip, recording: Path) -> None:
    """A gallery on ``clip`` whose controller replays ``recording`` plays 20 frames and ends
    cleanly, the controller never connected."""
    from installation.runtime.gallery import Gallery
    from runtime_helpers import gallery_config, until

    config = gallery_config(tmp_path, f"replay:{clip}",
                            controller=f'device = "replay:{recording}"')
    gallery = Gallery(config, pace=False, on_frame=until(lambda g: g.frames_drawn >= 20))
    assert gallery.run() == 0 and gallery.frames_drawn >= 20
    assert not gallery.parts.controller.connected


def test_run_keeps_going_without_a_missing_recording(tmp_path, fixture_clips):
    play_20_frames_unconnected(tmp_path, fixture_clips["pendulum"], tmp_path / "missing.jsonl")


# A recording that is not one: a binary file, a line cut short by a crash, a garbled line
NOT_RECORDINGS = {
    "binary": b"\xff\xfe\x00\x01\x89PNG\r\n\x1a\n" + bytes(range(256)),
    "truncated": b'{"descriptor": "' + DS4.hex().encode() + b'"}\n{"t": 0.05, "repo',
    "garbled": b'{"descriptor": "' + DS4.hex().encode() + b'"}\n{"t": 0.05, "report": "01"}}{\n',
    "huge number": b'{"descriptor": "' + DS4.hex().encode() + b'", "vendor_id": 1e999}\n',
}


@pytest.mark.parametrize("kind", sorted(NOT_RECORDINGS))
def test_a_file_that_is_not_a_recording_is_one_recording_error(tmp_path, kind):
    path = tmp_path / "r.jsonl"
    path.write_bytes(NOT_RECORDINGS[kind])
    with pytest.raises(RecordingError, match=rf"^{path}:\d+: not a controller recording"):
        Recording.load(path)


@pytest.mark.parametrize("kind", ["binary", "truncated"])
@pytest.mark.parametrize("command", ["synth", "motion"])
def test_synth_and_motion_refuse_a_file_that_is_not_a_recording_in_one_line(tmp_path, kind,
                                                                               command):
    path = tmp_path / "r.jsonl"
    path.write_bytes(NOT_RECORDINGS[kind])
    if command == "synth":
        source = str(ROOT / "fixtures" / "clips" / "pendulum.avi")
    else:
        from fixtures.mocap.walker import walker
        source = str(tmp_path / "w.bvh")
        Path(source).write_text(walker()[0])
    res = run_cli(command, source, "--frames", "5", "--controller", f"replay:{path}",
                  timeout=120)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert f"{path}:" in lines[0] and "not a controller recording" in lines[0]


def test_a_binary_recording_is_said_once_and_waited_for_until_readable(tmp_path, caplog):
    path = tmp_path / "r.jsonl"
    path.write_bytes(NOT_RECORDINGS["binary"])
    clock = ManualClock()
    ctl = open_controller(f"replay:{path}", clock=clock, wait_for_file=True)
    for k in range(10):  # every poll past the rescan interval tries the file again
        clock.set(k * 0.6)
        state = ctl.poll()
        assert not state.connected and state.axes == {}
    said = [r.getMessage() for r in caplog.records if "not UTF-8" in r.getMessage()]
    assert len(said) == 1 and str(path) in said[0]
    shutil.copy(FIXTURES / "ds4_right_left.jsonl", path)
    clock.set(10.0)
    assert ctl.poll().connected


@pytest.mark.parametrize("kind", ["binary", "truncated"])
def test_run_keeps_playing_on_a_file_that_is_not_a_recording(tmp_path, fixture_clips, kind,
                                                             caplog):
    path = tmp_path / "r.jsonl"
    path.write_bytes(NOT_RECORDINGS[kind])
    play_20_frames_unconnected(tmp_path, fixture_clips["pendulum"], path)
    said = [r for r in caplog.records if "not a controller recording" in r.getMessage()]
    assert len(said) == 1 and not any(r.exc_info for r in caplog.records), caplog.text
