"""The one atomic writer behind every output file: /dev/full (a disk that is always full)
written in place in one line, the old file kept whole when a write fails, a device never
renamed over."""
from __future__ import annotations

import errno
import os
import stat

import pytest

from capture.durable import atomic_file
from helpers import run_cli
from installation.errors import CannotWrite
from installation.files import write_file


@pytest.fixture(scope="module")
def bvh(tmp_path_factory):
    from fixtures.mocap.walker import walker
    path = tmp_path_factory.mktemp("bvh") / "w.bvh"
    path.write_text(walker()[0])
    return str(path)


def test_onto_dev_full_is_one_line_and_the_device_stays(bvh):
    """A device is written in place, never renamed over; its full disk is one line. (Every
    output onto a folder, a missing folder and a full tmpfs: test_cli_output_options.py.)"""
    res = run_cli("motion", bvh, "--frames", "5", "--bvh-out", "/dev/full", timeout=300)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and lines == [
        "installation motion: error: /dev/full: cannot write it (the disk is full); give a path "
        "in a writable folder with space"], res.stderr
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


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
