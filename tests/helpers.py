"""Helpers the tests import: where the repository and its real clips are, and the command line
run as a user runs it. (Fixtures stay in conftest.py, where pytest finds them.)"""
from __future__ import annotations

import subprocess
import sys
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
