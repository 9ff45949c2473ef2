"""Shared test fixtures: the synthetic clips (generated once per run) and ../shared."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
CLIPS = SHARED / "clips"


@pytest.fixture(scope="session")
def fixture_clips(tmp_path_factory) -> dict[str, Path]:
    """The generator's clips, made afresh in a temp folder (so the test also checks the committed
    generator, not only its committed output)."""
    sys.path.insert(0, str(ROOT / "fixtures"))
    import generate  # noqa: E402  (fixtures/generate.py)

    return generate.generate(tmp_path_factory.mktemp("fixtures"))


@pytest.fixture(scope="session")
def truth(fixture_clips):
    return {name: json.loads(path.with_suffix(".json").read_text())
            for name, path in fixture_clips.items()}


def shared_clip(name: str) -> Path:
    path = CLIPS / name
    if not path.exists():
        pytest.skip(f"{path} is absent: the real clips live in ../shared/clips beside the repo")
    return path


def run_cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run the installed ``installation`` command as a user would."""
    return subprocess.run([sys.executable, "-m", "installation.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)
