"""Under CI a skipped test is a failure: a test that cannot run on the CI machine (a missing
package, a missing X server, a missing fixture) proves nothing, and a green run must mean every
test ran. Outside CI (``CI`` unset) skips stay skips, so a developer's partial machine still
runs what it can. Loaded by conftest.py; ``.ci/run`` sets ``CI=true``.
"""
from __future__ import annotations

import os

import pytest


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def _skipped(config: pytest.Config) -> list:
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    return list(reporter.stats.get("skipped", [])) if reporter is not None else []


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if in_ci() and exitstatus == pytest.ExitCode.OK and _skipped(session.config):
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
    _exit_status["code"] = int(session.exitstatus)


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    skipped = _skipped(config)
    if not (in_ci() and skipped):
        return
    terminalreporter.write_line(
        f"FAILED: {len(skipped)} skipped under CI=true; every test must run here (install what "
        "the reasons below name, e.g. with .ci/setup):", red=True, bold=True)
    for report in skipped:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        terminalreporter.write_line(f"  {report.nodeid}: {reason}")


_exit_status = {"code": 0}


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """Leave past daemon threads still inside native code, as the console script does
    (installation.cli.run): a gallery test's analysis thread in the middle of a HiGHS solve at
    interpreter exit aborts the whole run with SIGABRT after every test has passed."""
    import sys
    import threading
    if any(t is not threading.main_thread() and t.is_alive() for t in threading.enumerate()):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status["code"])
