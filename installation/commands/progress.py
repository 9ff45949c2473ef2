"""A progress bar on stderr for work that takes more than a second (tqdm, shown after 1 s).

Only on a terminal: the bar is for a person watching. On a pipe, a file or the journal its
carriage-return redraws are noise around the lines that matter (a refusal, a warning), and
whether it appears would depend on how fast the machine is.
"""
from __future__ import annotations

import sys


class StageProgress:
    """Adapts the core's ``progress(stage, done, total)`` callback to one tqdm bar."""

    def __init__(self, description: str, enabled: bool = True, stream=None):
        """``stream``: where the bar goes, sys.stderr (as it is at the first step) if None."""
        self._bar = None
        self._description = description
        self._enabled = enabled
        self._stream = stream

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self._enabled:
            return
        if self._bar is None:
            stream = sys.stderr if self._stream is None else self._stream
            if not stream.isatty():
                self._enabled = False
                return
            from tqdm import tqdm  # on first use: a command's --help need not load it
            self._bar = tqdm(total=total, desc=self._description, file=stream, delay=1.0,
                             leave=False, unit="step")
        self._bar.set_postfix_str(stage, refresh=False)
        self._bar.update(done - self._bar.n)  # update() honours tqdm's delay; refresh() not
        if done >= total:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def load_with_progress(path: str):
    """The clip at ``path``, whole, with a "decoding" bar (flow and loop need every frame)."""
    from capture import load_clip

    decoding = StageProgress("decoding", enabled=True)
    try:
        return load_clip(path, progress=lambda done, total: decoding("decoding", done, total))
    finally:
        decoding.close()
