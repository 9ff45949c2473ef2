"""The console script's exit survives a daemon thread that is still inside native code.

HiGHS (the texture's jump selection) runs C++ worker threads; a process that exits while a
daemon thread is in the middle of a solve dies of SIGABRT in the C++ exit handlers
("terminate called without an active exception") after its work is done. The gallery's
SIGTERM test met this as a crash; here a solve is kept running at exit on purpose. Whether a
plain exit aborts depends on where the solve is at that instant (it did in 3 of 3 runs by hand,
not in one CI run), so only the console script's exit, which must never abort, is asserted.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import sys, threading, time
import numpy as np
from scipy.optimize import linprog
from installation import cli

def solve_forever(started):
    rng = np.random.default_rng(0)
    started.set()
    while True:
        a = rng.random((200, 200))
        linprog(-np.ones(200), A_ub=a, b_ub=np.ones(200), method="highs-ds")

started = threading.Event()
threading.Thread(target=solve_forever, args=(started,), daemon=True).start()
started.wait()
time.sleep(0.3)  # the stimulus: the exit must come while the thread is inside a HiGHS solve
sys.argv = ["installation", "text", "--help"]
{exit}
"""


def _exit_code(exit_call: str) -> int:
    done = subprocess.run([sys.executable, "-c", SCRIPT.format(exit=exit_call)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    return done.returncode


def test_the_console_script_exits_with_the_commands_code_past_a_native_solve():
    assert _exit_code("cli.run()") == 0
