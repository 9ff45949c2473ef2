"""Every ``--*-out`` file of analyze, synth and motion onto a folder, into a missing folder and
onto /dev/full (a disk that is always full): one line, exit code 2, nothing left behind; and
the one atomic writer behind them keeps the old file whole when a write fails."""
from __future__ import annotations

import errno
import os
import stat

import pytest

from capture.durable import atomic_file
from helpers import ROOT, run_cli
from installation.errors import CannotWrite
from installation.files import write_file

CLIP = str(ROOT / "fixtures" / "clips" / "pendulum.avi")


@pytest.fixture(scope="module")
def bvh(tmp_path_factory):
    from fixtures.mocap.walker import walker
    path = tmp_path_factory.mktemp("bvh") / "w.bvh"
    path.write_text(walker()[0])
    return str(path)


OUTPUTS = [  # (command and its input, the option)
    ("analyze", "--out"),
    ("synth", "--sequence-out"),
    ("motion", "--bvh-out"),
    ("motion", "--sequence-out"),
]
TARGETS = ["folder", "missing folder", "/dev/full"]


@pytest.mark.parametrize("target", TARGETS)
@pytest.mark.parametrize("command, option", OUTPUTS)
def test_an_output_that_cannot_be_written_is_one_line(tmp_path, bvh, command, option, target):
    folder = tmp_path / "out"
    folder.mkdir()
    path = {"folder": str(folder), "missing folder": str(tmp_path / "no" / "such" / "f.out"),
            "/dev/full": "/dev/full"}[target]
    source = bvh if command == "motion" else CLIP
    extra = ["--frames", "5"] if command != "analyze" else []
    res = run_cli(command, source, *extra, option, path, timeout=300)
    lines = [ln for ln in res.stderr.replace("\r", "\n").splitlines()
             if ln.strip() and not ln.startswith("analysing")]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert lines[0].startswith(f"installation {command}: error: {path}: cannot write it ("), \
        lines[0]
    assert "Traceback" not in res.stderr
    why = {"folder": "it is a folder", "missing folder": "its folder does not exist",
           "/dev/full": "the disk is full"}[target]
    assert why in lines[0]
    assert os.listdir(folder) == [] and not (tmp_path / "no").exists()  # nothing left behind
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # written in place, never renamed over


def test_a_failed_write_keeps_the_old_file_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "seq.json"
    path.write_text("old\n")

    def fill(fh):
        fh.write("new, half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    with pytest.raises(CannotWrite, match=r"seq.json: cannot write it \(the disk is full\); "
                                          "nothing was left there"):
        write_file(path, fill)
    assert path.read_text() == "old\n" and os.listdir(tmp_path) == ["seq.json"]
    write_file(path, lambda fh: fh.write("new\n"))
    assert path.read_text() == "new\n" and os.listdir(tmp_path) == ["seq.json"]
    mode = stat.S_IMODE(os.stat(path).st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask  # the usual permissions, not a temporary file's 0600


def test_the_atomic_writer_writes_a_device_in_place(tmp_path):
    with atomic_file("/dev/null", "wb") as fh:
        fh.write(b"gone")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    with pytest.raises(OSError) as caught:
        with atomic_file("/dev/full", "w") as fh:
            fh.write("x" * 10_000)
    assert caught.value.errno == errno.ENOSPC
