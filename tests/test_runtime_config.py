"""The gallery config: every wrong key, type or value is named with what to do; devices checked."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from installation.controllers.mapping import ControlMapping
from installation.runtime.config import ConfigError, default_config, load_config, parse_config
from installation.runtime.ops.checks import check_devices
from installation.texture.analysis import TextureParams

ROOT = Path(__file__).resolve().parents[1]


def problems(text: str) -> list[str]:
    with pytest.raises(ConfigError) as caught:
        parse_config(text, "g.toml")
    message = str(caught.value)
    for leak in ("pydantic", "Traceback", "Input should", "For further information"):
        assert leak not in message
    assert message.splitlines() == caught.value.problems
    return caught.value.problems


def only_problem(text: str) -> str:
    found = problems(text)
    assert len(found) == 1, found
    return found[0]


def test_the_example_loads_and_holds_the_defaults(monkeypatch):
    monkeypatch.delenv("VT_STORE", raising=False)
    assert load_config(ROOT / "gallery.toml") == default_config()


def test_the_commented_examples_in_the_example_load_too():
    text = (ROOT / "gallery.toml").read_text()
    text = re.sub(r"(?m)^# (hours = \[|    \{ days|ranges = \[|  \{ name|\]|monitor|fps|"
                  r"timezone)", r"\1", text)
    text = text.replace('# token = "..."', 'token = "0123456789abcdefXYZ"')
    config = parse_config(text, "gallery.toml")
    assert [h.days for h in config.schedule.hours] == [(1, 2, 3, 4), (5, 6), (4,)]
    assert config.display.monitor == 0 and config.schedule.timezone == "Europe/Berlin"
    assert [(r.name, r.start, r.end) for r in config.controller.ranges] == [
        ("slow", 0.0, 4.0), ("fast", 4.0, 10.0)]


def test_an_empty_file_is_the_default_config():
    assert parse_config("", "g.toml") == default_config()


def test_unknown_key_and_section_are_named_with_the_known_ones():
    assert only_problem("[camera]\nsoruce = 'v4l2:0'") == (
        "g.toml: camera.soruce: unknown key; remove it or fix its spelling "
        "(keys here: source, width, height, fps, depth)")
    line = only_problem("[camra]\nsource = 'v4l2:0'")
    assert line.startswith("g.toml: [camra]: unknown section") and "camera" in line


def test_wrong_types_name_the_key_the_type_and_an_example():
    assert only_problem("[display]\nfullscreen = 'yes'") == (
        'g.toml: display.fullscreen: must be true or false, not "yes" (a string); '
        "write e.g. fullscreen = true")
    assert "camera.width: must be an integer, not 1.5" in only_problem("[camera]\nwidth = 1.5")
    assert "camera.fps: must be a number" in only_problem("[camera]\nfps = '30'")
    assert "display.monitor: must be a monitor index" in only_problem("[display]\nmonitor = 1.5")
    assert "display.size: has too few items" in only_problem("[display]\nsize = [1920]")
    assert only_problem("camera = 3") == "g.toml: camera: must be a table, not 3 (an integer)"


def test_wrong_values_name_the_key_and_the_choices():
    assert only_problem("[display]\noutput = 'tv'") == (
        'g.toml: display.output: must be one of "window", "headless", "video" or "png", '
        'not "tv" (a string)')
    assert "recording.seconds: must be at most 120" in only_problem("[recording]\nseconds = 500")
    assert "texture.alpha: must be less than 1" in only_problem("[texture]\nalpha = 1.0")
    assert "camera.source: unknown source" in only_problem("[camera]\nsource = 'webcam'")
    assert "controller.device: unknown controller" in only_problem("[controller]\ndevice = 'pad'")
    assert "display.path: a video file must end in" in only_problem(
        "[display]\noutput = 'video'\npath = 'out.mov'")
    assert "attract.crossfade_seconds: must be shorter" in only_problem(
        "[attract]\nclip_seconds = 2.0\ncrossfade_seconds = 3.0")
    assert "logging.backups: must be at least 1" in only_problem("[logging]\nbackups = 0")


def test_every_problem_is_reported_at_once_one_per_line():
    found = problems("[camera]\nwidth = -1\nbogus = 1\n[display]\nfit = 'stretch'")
    assert ([line.split(": ")[1] for line in found]
            == ["camera.width", "camera.bogus", "display.fit"])


def test_toml_syntax_errors_give_line_and_column():
    line = only_problem("[camera]\nsource = v4l2:0\n")
    assert line.startswith("g.toml:2:10: TOML syntax error") and "quotes" in line


def test_a_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "nope.toml")


def test_public_listen_needs_a_token():
    line = only_problem("[status]\nlisten = '0.0.0.0:8321'")
    assert line.startswith("g.toml: status.token: is required") and "secrets" in line
    config = parse_config("[status]\nlisten = '0.0.0.0:0'\ntoken = 'abcdefghijklmnop1234'", "g")
    assert (config.status.host, config.status.port) == ("0.0.0.0", 0)
    assert parse_config("[status]\nlisten = '[::1]:9000'", "g").status.host == "::1"
    assert "status.token: must be at least 16" in only_problem("[status]\ntoken = 'short'")
    assert "status.listen" in only_problem("[status]\nlisten = 'localhost'")


def test_controller_mapping_errors_name_the_mapping_key():
    assert only_problem("[controller.mapping]\nstick_dead_zone = 'a'").startswith(
        "g.toml: controller.mapping.stick_dead_zone: must be a number")
    assert "controller.mapping.mode: control mode must be one of" in only_problem(
        "[controller.mapping]\nmode = 'fly'")
    assert "controller.mapping.jump: unknown key" in only_problem("[controller.mapping]\njump = 1")
    assert "controller.mapping.buttons: unknown controller action" in only_problem(
        "[controller.mapping.buttons]\ndance = 'Button 1'")
    assert "controller.mapping.stick: must be a name or a list" in only_problem(
        "[controller.mapping]\nstick = 'XY'")
    config = parse_config("[controller.mapping]\nmode = 'range'\ntrigger = 'Z'\n"
                          "[controller.mapping.buttons]\nrecord = ['Button 5', 'Button 6']", "g")
    mapping = config.controller.mapping
    assert isinstance(mapping, ControlMapping) and mapping.mode == "range"
    assert mapping.trigger == ("Z",) and mapping.buttons["record"] == ("Button 5", "Button 6")


def test_range_targets_are_checked():
    assert "ends (1.0 s) before it starts (2.0 s)" in only_problem(
        "[controller]\nranges = [{name = 'slow', start = 2.0, end = 1.0}]")
    assert "controller.range_count" in only_problem("[controller]\nrange_count = 0")
    config = parse_config("[controller]\nranges = [{name = 'a', start = 0, end = 1.5}]", "g")
    import numpy as np

    from installation.runtime.assemble import texture_settings
    from installation.texture.analysis import analyze_features
    settings = texture_settings(config)
    assert settings.range_spans == ((0.0, 1.5),)
    rng = np.random.default_rng(0)
    analysis = analyze_features(rng.random((120, 8)).cumsum(0) % 1.0, TextureParams())
    tables = settings.steering_tables(analysis, np.zeros((120, 2)), fps=30.0)
    assert tables.ranges == [(0, 44)]


def test_schedule_values_are_checked():
    assert "schedule.hours[0].days: cannot read" in only_problem(
        "[schedule]\nhours = [{days = 'weekdays', open = '10:00', close = '18:00'}]")
    assert "schedule.hours[0].close: must be a time of day" in only_problem(
        "[schedule]\nhours = [{days = 'daily', open = '10:00', close = '25:00'}]")
    assert "schedule.hours[0].close: equals open" in only_problem(
        "[schedule]\nhours = [{days = 'daily', open = '10:00', close = '10:00'}]")
    assert "schedule.hours[0].close: is required" in only_problem(
        "[schedule]\nhours = [{days = 'daily', open = '10:00'}]")
    assert "schedule.timezone: unknown time zone" in only_problem("[schedule]\ntimezone = 'Mars'")
    toml_time = parse_config("[schedule]\nhours = [{days = 'fri-mon', open = 20:00:00, "
                             "close = '02:00'}]", "g")
    assert toml_time.schedule.hours[0].days == (0, 4, 5, 6)


def test_texture_params_and_byte_counts():
    config = parse_config("[texture]\ntaps = 1\nalpha = 0.99\nmin_gap = 5\n"
                          "[library]\nmax_bytes = 5e9", "g")
    # the section's crossfade (3 by default) travels with the method: the dwell outlasts it
    assert config.texture_params() == TextureParams(taps=1, alpha=0.99, min_gap=5, crossfade=3)
    assert config.texture_params().dwell == 9  # 0.3 s at 30 fps, more than crossfade + 2
    assert config.library.max_bytes == 5_000_000_000 and isinstance(config.library.max_bytes, int)
    assert "library.max_bytes: must be an integer" in only_problem("[library]\nmax_bytes = 1.5")


# --- check_devices --------------------------------------------------------------------------

def headless(text: str = "") -> str:
    return text + "\n[display]\noutput = 'headless'\n"


def test_missing_replay_files_and_devices_are_named(tmp_path):
    config = parse_config(headless(f"""
[camera]
source = "replay:{tmp_path}/gone.avi"
[controller]
device = "replay:{tmp_path}/gone.jsonl"
[texture]
regions = "{tmp_path}/regions.json"
[schedule]
closed = "{tmp_path}/closed.png"
"""), "g")
    found = check_devices(config)
    assert [p.key for p in found] == ["camera.source", "controller.device", "texture.regions",
                                      "schedule.closed"]
    assert [p.fatal for p in found] == [False, False, True, True]  # devices may come later
    video = tmp_path / "clip.avi"
    video.write_bytes(b"RIFF")
    config = parse_config(
        headless(f'[camera]\nsource = "replay:{video}"\n[controller]\ndevice = "none"'), "g")
    assert check_devices(config) == []


def test_a_v4l2_device_that_is_not_there():
    found = check_devices(parse_config(headless("[camera]\nsource = 'v4l2:/dev/video987'"), "g"))
    assert found and str(found[0]).startswith("camera.source: /dev/video987 does not exist")
    found = check_devices(parse_config(headless("[camera]\nsource = 'v4l2:No Such Camera'"), "g"))
    assert found and str(found[0]).startswith("camera.source: v4l2: no camera named")


def test_a_folder_that_cannot_be_created(tmp_path):
    (tmp_path / "file").write_text("in the way")
    config = parse_config(headless(f"[camera]\nsource = 'replay:{__file__}'\n"
                                   f"[library]\nstore = '{tmp_path}/file/clips'"), "g")
    assert [p.key for p in check_devices(config)] == ["library.store"]


def test_window_output_without_a_display_suggests_headless(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    found = check_devices(parse_config(f"[camera]\nsource = 'replay:{__file__}'", "g"))
    assert len(found) == 1 and str(found[0]).startswith("display.output:")
    assert 'output = "headless"' in str(found[0])


def test_a_display_that_does_not_answer(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":9876")
    found = check_devices(parse_config(f"[camera]\nsource = 'replay:{__file__}'", "g"))
    assert len(found) == 1 and "cannot be used" in str(found[0])


@pytest.fixture(scope="module")
def xvfb():
    """A private Xvfb server, or skip without one."""
    binary = shutil.which("Xvfb")
    if binary is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    read_fd, write_fd = os.pipe()
    server = subprocess.Popen([binary, "-displayfd", str(write_fd), "-screen", "0", "640x480x24",
                               "-nolisten", "tcp"], pass_fds=(write_fd,),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    with os.fdopen(read_fd) as ready:
        number = ready.readline().strip()
    yield f":{number}"
    server.terminate()
    server.wait(10)


def test_monitors_are_checked_on_the_display(xvfb, monkeypatch):
    monkeypatch.setenv("DISPLAY", xvfb)
    base = f"[camera]\nsource = 'replay:{__file__}'\n[display]\n"
    assert check_devices(parse_config(base + "monitor = 0", "g")) == []
    found = check_devices(parse_config(base + "monitor = 3", "g"))
    assert len(found) == 1
    assert str(found[0]).startswith("display.monitor: no connected monitor matches 3")
    assert "0 = " in str(found[0])
    found = check_devices(parse_config(base + "monitor = 'HDMI-9'", "g"))
    assert len(found) == 1
    assert str(found[0]).startswith('display.monitor: no connected monitor matches "HDMI-9"')


@pytest.mark.parametrize("scheme", ["replay", "depthai-replay"])
def test_a_clip_folder_is_a_replay_source_and_a_folder_that_is_no_clip_is_named(
        tmp_path, scheme):
    from depth_clip import generate_depth_clip
    folder = generate_depth_clip(tmp_path, frames=4)
    ok = parse_config(headless(f'[camera]\nsource = "{scheme}:{folder}"\n'
                               '[controller]\ndevice = "none"'), "g")
    assert check_devices(ok) == []
    (tmp_path / "empty").mkdir()
    bad = parse_config(headless(f'[camera]\nsource = "{scheme}:{tmp_path / "empty"}"\n'
                                '[controller]\ndevice = "none"'), "g")
    [problem] = check_devices(bad)
    assert problem.key == "camera.source" and not problem.fatal
    assert "is a folder but not a whole clip" in problem.message
