"""The CI gate: with CI=true a run with a skipped test fails and says why; without, it passes."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def run_pytest(folder: Path, ci: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["PYTHONPATH"] = str(TESTS)
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "skipgate",
                           "-p", "no:cacheprovider", str(folder)], cwd=folder, env=env,
                          capture_output=True, text=True, timeout=120)


def test_a_skip_fails_under_ci_and_only_there(tmp_path):
    (tmp_path / "test_probe.py").write_text(
        "import pytest\n\ndef test_runs():\n    pass\n\n"
        "def test_cannot_run():\n    pytest.skip('no such device')\n")
    res = run_pytest(tmp_path, "true")
    assert res.returncode == 1, res.stdout
    assert "1 skipped under CI=true" in res.stdout and "no such device" in res.stdout
    assert run_pytest(tmp_path, None).returncode == 0


def test_a_run_without_skips_passes_under_ci(tmp_path):
    (tmp_path / "test_probe.py").write_text("def test_runs():\n    pass\n")
    res = run_pytest(tmp_path, "true")
    assert res.returncode == 0, res.stdout


def test_a_failure_keeps_its_own_exit_code_under_ci(tmp_path):
    (tmp_path / "test_probe.py").write_text(
        "import pytest\n\ndef test_fails():\n    assert False\n\n"
        "def test_cannot_run():\n    pytest.skip('no such device')\n")
    assert run_pytest(tmp_path, "true").returncode == 1
