"""The method's settings a person may set, and their bounds, declared once.

:meth:`TextureParams.validate <installation.texture.analysis.TextureParams.validate>`, the
command line's options (``installation.commands.number``) and the gallery config's
``[texture]`` fields all check the same :class:`Bounds`, and the defaults are TextureParams'
own, so no two places can disagree on what a setting may be.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Bounds:
    """The finite numbers a setting may take: [low, high], ``above`` and ``below`` excluding
    that end. Upper bounds keep the work one value can ask for bounded. Every numeric option of
    the command line is one of these (``installation.commands.number``)."""

    kind: type
    low: float | None = None
    high: float | None = None
    above: bool = False
    below: bool = False
    meaning: str = ""  # what the setting is, for the message when a value is out of bounds

    def holds(self, value) -> bool:
        if value is None or not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.above else value < self.low):
            return False
        return self.high is None or (value < self.high if self.below else value <= self.high)

    def describe(self) -> str:
        """``greater than 0 and at most 8``: the bounds as a person reads them."""
        def show(v: float) -> str:
            return f"{int(v):,}" if float(v).is_integer() else f"{v:g}"
        parts = [f"{'greater than' if self.above else 'at least'} {show(self.low)}"] \
            if self.low is not None else []
        if self.high is not None:
            parts.append(f"{'less than' if self.below else 'at most'} {show(self.high)}")
        return " and ".join(parts)

    def pydantic(self) -> dict:
        """The bounds as pydantic ``Field`` constraints (``gt``/``ge``, ``lt``/``le``)."""
        out = {}
        if self.low is not None:
            out["gt" if self.above else "ge"] = self.low
        if self.high is not None:
            out["lt" if self.below else "le"] = self.high
        return out


# The method's settings a person may set (command-line options, the config's [texture]), by
# their TextureParams name. The defaults are TextureParams' own.
SETTINGS = {
    "feature_width": Bounds(int, 4, 4096, meaning="the feature width (pixels)"),
    "taps": Bounds(int, 0, 64, meaning="taps (0: no dynamics filter)"),
    "p": Bounds(float, 0, 8, above=True, meaning="p, the exponent on transition costs"),
    "alpha": Bounds(float, 0, 1, above=True, below=True,
                    meaning="alpha, the discount of the future cost"),
    "sigma": Bounds(float, 0, None, above=True, meaning="sigma"),
    "jump_rate": Bounds(float, 0, 1000, meaning="the jump rate (jumps per second; 0: off)"),
    "sigma_multiple": Bounds(float, 0, 1e6, above=True, meaning="the sigma multiple"),
    "prune_threshold": Bounds(float, 0, 1, below=True, meaning="the prune threshold"),
    "min_gap": Bounds(int, 1, 100_000, meaning="the minimum jump gap (frames)"),
    "variety": Bounds(float, 0, 2, meaning="the share of the paper's variety kept"),
    "min_dwell": Bounds(float, 0, 60, meaning="the minimum dwell after a jump (seconds)"),
}
