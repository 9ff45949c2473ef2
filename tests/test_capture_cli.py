"""``record``, ``clips`` and ``devices`` end to end, on the command module's own parser (so these
tests do not depend on the other command groups)."""
from __future__ import annotations

import argparse

import pytest

from installation.commands import capture as commands
from test_capture_support import write_clip


def run(argv):
    parser = argparse.ArgumentParser()
    commands.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.handler(args)


def test_record_then_list(tmp_path, capsys):
    video = tmp_path / "in.avi"
    write_clip(video, frames=40, fps=30.0)
    store = tmp_path / "store"
    assert run(["record", "--source", f"replay:{video}", "--store", str(store),
                "--frames", "25", "--name", "first"]) == 0
    assert run(["record", "--source", f"replay:{video}", "--store", str(store),
                "--name", "whole"]) == 0  # until the file ends
    (store / "broken").mkdir()
    capsys.readouterr()
    assert run(["clips", "--store", str(store)]) == 0
    out, err = capsys.readouterr()
    lines = {line.split()[0]: line.split() for line in out.splitlines()[1:]}
    assert lines["first"][1:4] == ["25", "0.8", "160x120"]
    assert lines["whole"][1] == "40" and lines["whole"][-1] == f"replay:{video}"
    assert "broken" in err and "skipped" in err


def test_store_defaults_to_vt_store(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("VT_STORE", str(tmp_path / "env-store"))
    assert run(["clips"]) == 0
    assert str(tmp_path / "env-store") in capsys.readouterr().out


def test_devices_answers_when_the_oak_search_hangs(capsys, monkeypatch):
    """A depthai search that never answers (a misbehaving USB stack) costs the command its
    --timeout, then a note; the cameras it did find are still listed."""
    import threading

    from capture import discovery
    hung = threading.Event()
    monkeypatch.setattr(discovery, "_oak_devices", lambda: hung.wait() and [])
    try:
        assert run(["devices", "--timeout", "0.2"]) == 0
    finally:
        hung.set()
    out, err = capsys.readouterr()
    assert out.strip() and "the depthai search did not answer within 0.2 s" in err


def test_missing_camera_is_one_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="plugged in"):
        run(["record", "--source", "v4l2:/dev/video-absent", "--store", str(tmp_path)])


def test_record_with_depth_from_a_clip_folder_keeps_every_depth_frame(tmp_path):

    import numpy as np

    from capture import ClipLibrary, read_depth
    from depth_clip import generate_depth_clip
    from installation.errors import UserError
    folder = generate_depth_clip(tmp_path / "src", frames=8)
    store = tmp_path / "store"
    assert run(["record", "--source", f"replay:{folder}", "--store", str(store),
                "--name", "again", "--depth"]) == 0
    clip = {c.name: c for c in ClipLibrary(str(store)).scan()[0]}["again"]
    assert clip.frames == 8 and clip.has_depth
    for i in range(8):  # lossless: the same millimetres
        assert np.array_equal(read_depth(clip.folder, i), read_depth(folder, i))
    video = tmp_path / "in.avi"
    write_clip(video, frames=5, fps=30.0)
    with pytest.raises(UserError, match="delivers no depth"):
        run(["record", "--source", f"replay:{video}", "--store", str(store), "--depth"])
