"""Every option that writes a file or a folder of files (``--out``, ``--*-out``, ``--plot``,
``--record``), found in the parser itself, so a new one is covered the day it is added: onto a
folder (a file, for a folder of outputs), into a folder that does not exist and onto a full
disk (a tmpfs filled to the last byte, in a mount namespace of its own) each is one line and
exit code 2, and nothing is left behind."""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pytest

from capture.clip_file import open_clip
from helpers import ROOT
from installation import cli
from installation.commands import controllers as controllers_command
from installation.commands import output_file, output_folder, output_video

CLIP = str(ROOT / "fixtures" / "clips" / "pendulum.avi")


def output_options() -> list[tuple[str, str, argparse.Action]]:
    """(command, option, action) of every option that names something to write."""
    root = cli.build_parser()
    sub = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction))
    found = []
    for command, parser in sub.choices.items():
        for action in parser._actions:
            for option in action.option_strings:
                if option.endswith("-out") or option in ("--out", "--plot", "--record"):
                    found.append((command, option, action))
    return found


OPTIONS = output_options()
IDS = [f"{c} {o}" for c, o, _ in OPTIONS]


def test_the_walk_finds_the_outputs_it_must():
    names = {(c, o) for c, o, _ in OPTIONS}
    assert {("analyze", "--out"), ("synth", "--sequence-out"), ("motion", "--bvh-out"),
            ("sprite", "--masks-out"), ("portrait", "--masks-out"), ("demo", "--out"),
            ("flow", "--sequence-out"), ("controllers", "--record")} <= names
    assert len(names) >= 17


@pytest.mark.parametrize("command, option, action", OPTIONS, ids=IDS)
def test_every_output_is_checked_when_parsed(command, option, action):
    """Through one of the two output types, so the refusals below come before any work."""
    assert action.type in (output_file, output_folder, output_video), \
        f"{command} {option}: no output type"


VIDEOS = [(c, o) for c, o, action in OPTIONS if action.metavar == "VIDEO"]


def test_every_video_out_is_a_video_type():
    assert {c for c, _ in VIDEOS} == {"synth", "flow", "loop", "sprite", "portrait", "motion"}
    assert all(a.type is output_video for c, o, a in OPTIONS if (c, o) in VIDEOS)


@pytest.mark.parametrize("command, option", VIDEOS, ids=[f"{c} {o}" for c, o in VIDEOS])
def test_a_video_suffix_without_a_codec_is_refused_when_parsed(capsys, tmp_path, command,
                                                               option):
    """synth, flow and loop found it only after the analysis and said "or pass fourcc", an
    option none of them has; motion, sprite and portrait each checked it in their own copy."""
    target = tmp_path / "out.txt"
    line = refused(capsys, minimal_argv(command) + [option, str(target)])
    assert line.startswith(f"installation {command}: error: argument {option}: {target}: no "
                           "video codec for that suffix; use one of .avi, .mkv, .mp4"), line
    assert os.listdir(tmp_path) == []


def minimal_argv(command: str) -> list[str]:
    """The command with a value for each positional and each required option: enough for
    argparse to get as far as the output option."""
    root = cli.build_parser()
    sub = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction))
    argv = [command]
    for action in sub.choices[command]._actions:
        if not action.option_strings and action.dest != "help":
            argv.append(CLIP)
        elif action.required:
            argv += [action.option_strings[0], "2"]
    return argv


def refused(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as exc:
        cli.build_parser().parse_args(argv)
    assert exc.value.code == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize("command, option, action", OPTIONS, ids=IDS)
def test_onto_the_wrong_kind_of_thing_is_one_line(capsys, tmp_path, command, option, action):
    folder_out = action.type is output_folder
    (tmp_path / "a-file").write_text("x")
    target = tmp_path / ("a-file" if folder_out else "")
    line = refused(capsys, minimal_argv(command) + [option, str(target)])
    assert line.startswith(f"installation {command}: error: argument {option}: {target}: ")
    assert ("it is a file, not a folder" if folder_out else "(it is a folder)") in line
    assert sorted(os.listdir(tmp_path)) == ["a-file"]


@pytest.mark.parametrize("command, option, action", OPTIONS, ids=IDS)
def test_into_a_missing_folder_is_one_line(capsys, tmp_path, command, option, action):
    target = tmp_path / "no" / "such" / "out.avi"
    line = refused(capsys, minimal_argv(command) + [option, str(target)])
    assert f"{target}: cannot write it (its folder {tmp_path / 'no' / 'such'} does not " \
           "exist)" in line, line
    assert os.listdir(tmp_path) == []


def test_a_folder_this_user_cannot_write_in_is_one_line(capsys, tmp_path, monkeypatch):
    """As the kernel answers a user without write permission there (root is never refused)."""
    monkeypatch.setattr(os, "access", lambda where, mode: os.fspath(where) != str(tmp_path))
    line = refused(capsys, ["analyze", CLIP, "--out", str(tmp_path / "g.npz")])
    assert line.endswith(f"(no permission to write in {tmp_path}); give a path in a folder this "
                         "user can write (see installation analyze --help)"), line
    line = refused(capsys, ["sprite", CLIP, "--frames", "5", "--masks-out", str(tmp_path)])
    assert f"(no permission to write in {tmp_path})" in line


# -- a full disk: the command runs, and its write fails -------------------------------------

@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A small clip of each kind the commands take (the pendulum's first 2 s at 80x60)."""
    import flow_clip
    import sprite_clip
    from depth_clip import generate_depth_clip
    from fixtures.mocap.walker import walker
    folder = tmp_path_factory.mktemp("inputs")
    with open_clip(CLIP) as reader:
        frames = [cv2.resize(f, (80, 60), interpolation=cv2.INTER_AREA)
                  for f in reader.frames(60)]
    flow_clip.write_clip(np.stack(frames), folder / "small.mkv", reader.header.fps)
    (folder / "w.bvh").write_text(walker()[0])
    flow_clip.generate(folder / "river.mkv", flow_clip.RiverSpec(frames=30))
    sprite = sprite_clip.write_sprite_clip(folder / "sprite", sprite_clip.SpriteClipSpec(
        frames=60, seed=33, body=(26, 10)))
    portrait = generate_depth_clip(folder, frames=40, size=(160, 120), seed=5)
    return {"clip": str(folder / "small.mkv"), "bvh": str(folder / "w.bvh"),
            "river": str(folder / "river.mkv"), "sprite": str(sprite), "portrait": str(portrait)}


RUNS = {  # each command as it runs with the output asked for; its output's file name
    ("analyze", "--out"): (["analyze", "{clip}"], "g.npz"),
    ("analyze", "--plot"): (["analyze", "{clip}"], "p.png"),
    ("regions", "--plot"): (["regions", "{clip}"], "p.png"),
    ("synth", "--sequence-out"): (["synth", "{clip}", "--frames", "5"], "s.json"),
    ("synth", "--out"): (["synth", "{clip}", "--frames", "5"], "v.avi"),
    ("motion", "--bvh-out"): (["motion", "{bvh}", "--frames", "5"], "m.bvh"),
    ("motion", "--sequence-out"): (["motion", "{bvh}", "--frames", "5"], "s.json"),
    ("motion", "--out"): (["motion", "{bvh}", "--frames", "5"], "v.avi"),
    ("sprite", "--masks-out"): (["sprite", "{sprite}", "--frames", "5"], "masks"),
    ("sprite", "--sequence-out"): (["sprite", "{sprite}", "--frames", "5"], "s.json"),
    ("sprite", "--out"): (["sprite", "{sprite}", "--frames", "5"], "v.avi"),
    ("flow", "--out"): (["flow", "{river}", "--frames", "5"], "v.avi"),
    ("flow", "--sequence-out"): (["flow", "{river}", "--frames", "5"], "s.json"),
    ("portrait", "--out"): (["portrait", "{portrait}", "--frames", "5"], "v.avi"),
    ("portrait", "--masks-out"): (["portrait", "{portrait}", "--frames", "5", "--out",
                                   "{elsewhere}/v.avi"], "masks"),
    ("demo", "--out"): (["demo", "--seconds", "1", "--headless"], "demo"),
    ("loop", "--out"): (["loop", "{clip}", "--period", "30"], "v.avi"),
    ("loop", "--plot"): (["loop", "{clip}", "--period", "30"], "p.png"),
}
NOT_RUN = {  # need a device, so not run in a subprocess
    ("controllers", "--record"),  # a HID controller: in-process below
    ("midi", "--record"),  # a MIDI port: in-process below
}


def test_every_output_has_a_full_disk_run():
    assert {(c, o) for c, o, _ in OPTIONS} == set(RUNS) | NOT_RUN


def can_mount_tmpfs() -> bool:
    if shutil.which("unshare") is None:
        return False
    done = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=4k tmpfs /mnt"],
                          capture_output=True)
    return done.returncode == 0


@pytest.mark.skipif(not can_mount_tmpfs(), reason="needs unshare -rm and a tmpfs mount (user "
                    "namespaces); /dev/full is tested in test_cli_output_paths.py")
@pytest.mark.parametrize("command, option", sorted(RUNS), ids=[f"{c} {o}" for c, o in
                                                               sorted(RUNS)])
def test_onto_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, inputs, command, option):
    argv, name = RUNS[command, option]
    disk, elsewhere = tmp_path / "disk", tmp_path / "elsewhere"
    disk.mkdir()
    elsewhere.mkdir()
    argv = [a.format(elsewhere=elsewhere, **inputs) for a in argv]
    script = (f'mount -t tmpfs -o size=256k tmpfs {disk} && '
              f'(cat /dev/zero > {disk}/.fill 2>/dev/null; true) && '
              f'"$@"; rc=$?; ls -A {disk} > {tmp_path}/left; exit $rc')
    done = subprocess.run(["unshare", "-rm", "sh", "-c", script, "sh", sys.executable, "-m",
                           "installation.cli", *argv, option, str(disk / name)],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    lines = [ln for ln in done.stderr.replace("\r", "\n").splitlines()
             if ln.startswith("installation ") or "Traceback" in ln]
    assert done.returncode == 2 and len(lines) == 1, done.stderr[-3000:]
    assert lines[0].startswith(f"installation {command}: error: "), lines[0]
    assert "disk is full" in lines[0] or "free" in lines[0] or "disk full" in lines[0], lines[0]
    assert (tmp_path / "left").read_text().split() == [".fill"]  # nothing torn left behind


@pytest.fixture
def full_disk(monkeypatch):
    """The atomic writer's temporary files written to /dev/full instead (a disk with no byte
    left): the kernel's own ENOSPC, on the writes of a recording run in-process."""
    import builtins

    import capture.durable

    def on_dev_full(fd, mode):
        os.close(fd)
        return builtins.open("/dev/full", mode)
    monkeypatch.setattr(capture.durable, "open", on_dev_full, raising=False)


def test_a_controller_recording_onto_a_full_disk_is_one_line(monkeypatch, tmp_path, capsys,
                                                             full_disk):
    from installation.controllers import ManualClock
    from test_controllers_cli import _fake_source
    clock = ManualClock()
    monkeypatch.setattr(controllers_command, "_source", lambda backend: _fake_source(clock=clock))
    monkeypatch.setattr(controllers_command, "clock", clock)
    out = tmp_path / "rec.jsonl"
    assert cli.main(["controllers", "--record", str(out), "--seconds", "0.7"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("installation")]
    assert err == [f"installation controllers: error: {out}: cannot write it (the disk is "
                   "full); nothing was left there; give a path in a writable folder with space"]
    assert os.listdir(tmp_path) == []  # neither the recording nor its temporary


def test_a_midi_recording_onto_a_full_disk_is_one_line(monkeypatch, tmp_path, capsys,
                                                       full_disk):
    from installation.commands import midi as midi_command
    from test_controllers_midi import PlayingPort, performance
    now = [0.0]
    port = PlayingPort(now, performance().messages)
    port.names = ["nanoKONTROL2 1"]
    monkeypatch.setitem(sys.modules, "mido", port)
    monkeypatch.setattr(midi_command, "clock", lambda: now[0])
    out = tmp_path / "perf.jsonl"
    assert cli.main(["midi", "--record", str(out), "--seconds", "30"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("installation")]
    assert err == [f"installation midi: error: {out}: cannot write it (the disk is full); "
                   "nothing was left there; give a path in a writable folder with space"]
    assert os.listdir(tmp_path) == []
