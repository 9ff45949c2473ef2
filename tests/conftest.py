"""Shared test fixtures: the synthetic clips (generated once per run), their ground truth and a
private X server. What tests import (paths, the real clips, the command line) is in helpers.py."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT
from skipgate import (  # noqa: F401 (hooks pytest finds by name)
    pytest_sessionfinish,
    pytest_terminal_summary,
    pytest_unconfigure,
)

# On the path once, for every test: fixtures/ (the clip generators, mocap/walker.py) first, and
# benchmarks/ (whose functions some tests run) last, since benchmarks/capture.py and render.py
# must not hide the packages of those names.
sys.path.insert(0, str(ROOT / "fixtures"))
sys.path.append(str(ROOT / "benchmarks"))

# fixtures shared across test modules: the headless GL context (gl), the disk that fills (disk)
pytest_plugins = ("render_helpers", "disk_helpers")


@pytest.fixture(scope="session")
def fixture_clips(tmp_path_factory) -> dict[str, Path]:
    """The generator's clips, made afresh in a temp folder (so the test also checks the committed
    generator, not only its committed output)."""
    import generate  # fixtures/generate.py

    return generate.generate(tmp_path_factory.mktemp("fixtures"))


@pytest.fixture(scope="session")
def truth(fixture_clips):
    return {name: json.loads(path.with_suffix(".json").read_text())
            for name, path in fixture_clips.items()}


XVFB = shutil.which("Xvfb") or ("/usr/bin/Xvfb" if os.path.exists("/usr/bin/Xvfb") else None)


@pytest.fixture(scope="module")
def display():
    """A private Xvfb server (1280x720x24) on a free display number, or skip without one."""
    if XVFB is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb); the window path needs an "
                    "X server")
    read_fd, write_fd = os.pipe()
    server = subprocess.Popen([XVFB, "-displayfd", str(write_fd), "-screen", "0", "1280x720x24",
                               "-nolisten", "tcp", "-noreset"], pass_fds=(write_fd,),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    with os.fdopen(read_fd) as ready:
        number = ready.readline().strip()  # Xvfb writes it once it accepts connections
    if not number:
        server.kill()
        pytest.fail("Xvfb did not start")
    old = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = f":{number}"
    yield os.environ["DISPLAY"]
    if old is None:
        del os.environ["DISPLAY"]
    else:
        os.environ["DISPLAY"] = old
    server.terminate()
    server.wait(10)
