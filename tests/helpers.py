"""Helpers the tests import: where the repository and its real clips are, the command line
run (or started) as a user runs it, and the one way a test waits for something another thread
or process does (:func:`wait_for`: on the condition, never a fixed time). (Fixtures stay in
conftest.py, where pytest finds them.)"""
from __future__ import annotations

import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REAL_CLIPS = ROOT / "fixtures" / "real"


def real_clip(name: str) -> Path:
    """One of the vendored real clips; a missing one is a broken checkout, so it fails."""
    path = REAL_CLIPS / name
    assert path.is_file(), f"{path} is missing: the real clips are part of the repository"
    return path


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run the installed ``installation`` command as a user would."""
    return subprocess.run([sys.executable, "-m", "installation.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def start_cli(*args: str) -> subprocess.Popen:
    """Start the ``installation`` command as a user would, its output piped as text, for a
    test that waits on it or signals it while it runs."""
    return subprocess.Popen([sys.executable, "-m", "installation.cli", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(predicate, seconds: float = 60.0, every: float = 0.1, what: str = "a condition"):
    """Poll ``predicate`` every ``every`` seconds until it returns something true (returned);
    fail after ``seconds``, a bound that only catches a hang (generous: a loaded two-core
    machine), never the time the test expects to wait."""
    end = time.monotonic() + seconds
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            raise AssertionError(f"waited {seconds:.0f} s for {what}")
        time.sleep(every)


def next_millisecond() -> None:
    """Wait until the wall clock is in the next millisecond, so that a clip started now is
    created after the last one (the library orders clips by creation time, to the ms)."""
    def now() -> str:
        return datetime.now(timezone.utc).isoformat(timespec="milliseconds")
    stamp = now()
    wait_for(lambda: now() != stamp, seconds=5.0, every=0.0005, what="the next millisecond")
