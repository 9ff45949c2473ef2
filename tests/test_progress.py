"""The commands' progress bar is drawn on a terminal only: on a pipe (a script, the journal, a
test) stderr holds the lines that matter and nothing whose presence depends on speed."""
from __future__ import annotations

import io

from installation.commands.progress import StageProgress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_no_bar_on_a_pipe_however_long_the_work():
    pipe = io.StringIO()
    bar = StageProgress("analysing 60 frames", stream=pipe)
    for done in range(1, 60):
        bar("costs", done, 60)
        assert bar._bar is None
    bar("costs", 60, 60)
    assert pipe.getvalue() == ""


def test_a_terminal_gets_the_bar_and_it_is_cleared_at_the_end():
    terminal = Terminal()
    bar = StageProgress("analysing 60 frames", stream=terminal)
    bar("costs", 1, 60)
    assert bar._bar is not None and bar._bar.total == 60 and bar._bar.n == 1
    bar._bar.delay = bar._bar.mininterval = 0  # drawn at once, not after its second
    bar("costs", 30, 60)
    assert "analysing 60 frames" in terminal.getvalue()
    bar("costs", 60, 60)
    assert bar._bar is None  # closed (leave=False clears its line)
