"""Smaller refusals: a listing that creates nothing, a store that cannot be written named by its
key, --monitor without --fullscreen, controller names no controller has, and a still clip told
that nothing in it moves."""
from __future__ import annotations

import pytest

from helpers import ROOT, run_cli
from installation.controllers import ControlMapping
from installation.controllers.usages import is_usage_name
from installation.runtime.config import ConfigError, parse_config
from installation.runtime.ops.checks import check_devices

CLIP = str(ROOT / "fixtures" / "clips" / "pendulum.avi")


def test_clips_does_not_create_a_missing_store(tmp_path):
    store = tmp_path / "typo"
    res = run_cli("clips", "--store", str(store))
    assert res.returncode == 0 and "no such folder" in res.stdout, res.stderr
    assert not store.exists()


def test_a_store_under_proc_is_named_by_its_key():
    config = parse_config('[library]\nstore = "/proc/vt-store"\n[display]\noutput = "headless"\n'
                          '[controller]\ndevice = "none"\n'
                          f'[camera]\nsource = "replay:{CLIP}"\n', "g.toml")
    problems = check_devices(config)
    assert len(problems) == 1 and str(problems[0]).startswith(
        "library.store: /proc/vt-store cannot be written or created by this user"), problems


def test_monitor_without_fullscreen_is_refused():
    res = run_cli("play", CLIP, "--monitor", "99", "--seconds", "1", "--controller", "none")
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert "--monitor 99: picks the monitor for --fullscreen" in lines[0]


def test_an_unknown_monitor_is_refused_in_fullscreen(display):
    res = run_cli("play", CLIP, "--fullscreen", "--monitor", "99", "--seconds", "1",
                  "--controller", "none")
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert (res.returncode == 2 and len(lines) == 1
            and "monitor 99 not found" in lines[0]), res.stderr


@pytest.mark.parametrize("name", ["Button 2", "Button 13", "X", "Ry", "Hat switch", "D-pad Up",
                                  "Vendor 0xff00:0x0020", "Button 2#2", "Throttle"])
def test_names_a_controller_can_have(name):
    assert is_usage_name(name)


@pytest.mark.parametrize("mapping", [{"buttons": {"record": "Cross"}},
                                     {"buttons": {"next_clip": ["Button 2", "Buton 3"]}},
                                     {"stick": ["X", "y"]}, {"trigger": "R2"}])
def test_unknown_control_names_are_refused(mapping):
    with pytest.raises(ValueError, match="no controller has a control named"):
        ControlMapping.from_dict(mapping)


def test_the_config_names_the_key_of_an_unknown_button():
    with pytest.raises(ConfigError) as exc:
        parse_config('[controller.mapping]\nbuttons = {record = "Cross"}\n', "g.toml")
    assert exc.value.problems == [
        "g.toml: controller.mapping.buttons: no controller has a control named 'Cross'; use HID "
        "names such as \"Button 2\", \"X\", \"Ry\" or \"Hat switch\"; see [controller.mapping] "
        "in the example gallery.toml"]


@pytest.mark.parametrize("error, one_line", [
    ("installation.errors:UserError", True), ("capture.errors:SourceNotFound", True),
    ("render.errors:RenderInputError", True), ("builtins:ValueError", False),
    ("builtins:KeyError", False)])
def test_cli_main_turns_the_roots_into_one_line_and_lets_a_bug_raise(monkeypatch, capsys,
                                                                      error, one_line):
    """A root's error is a message for a person (one line, exit 2); anything else is a bug,
    whose traceback must not be hidden."""
    import importlib

    from installation import cli
    module, name = error.split(":")
    kind = getattr(importlib.import_module(module), name)
    parser = cli.build_parser()

    def failing(args):
        raise kind("what is wrong; what to do")
    real = parser.parse_args
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    monkeypatch.setattr(parser, "parse_args", lambda argv: real(argv).__class__(
        **{**vars(real(argv)), "handler": failing}))
    argv = ["clips", "--store", "/nonexistent-store"]
    if one_line:
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.strip() == "installation clips: error: what is wrong; what to do"
    else:
        with pytest.raises(kind):
            cli.main(argv)


@pytest.mark.parametrize("argv", [["analyze"], ["analyze", "--incremental"],
                                  ["synth", "--frames", "5"]])
def test_a_still_clip_is_told_it_does_not_move(tmp_path, capsys, argv):
    """Sixty identical frames: every transition costs 0, which was told "too short, or every
    frame differs too much", the wrong advice for a clip in which nothing moves."""
    import cv2
    import numpy as np

    from installation.cli import main
    path = str(tmp_path / "still.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120))
    for _ in range(60):
        writer.write(np.full((120, 160, 3), 128, np.uint8))
    writer.release()
    assert main([argv[0], path, *argv[1:]]) == 2
    err = capsys.readouterr().err.strip()
    assert "every frame of the clip is the same picture: nothing moves" in err, err
    assert "\n" not in err
