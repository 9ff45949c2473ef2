"""User-control terms: extra per-destination costs added to C^p before the future-cost step.

Range control (a target range S of frames) makes the chain head for S and stay there; the
direction term compares each frame's velocity with a wanted direction. One future-cost
table is solved per control setting, so a change of control switches tables at once.
"""
from __future__ import annotations

import numpy as np

from installation.errors import UserError


def mean_cost(cost_p: np.ndarray) -> float:
    vals = cost_p[np.isfinite(cost_p) & (cost_p > 0)]
    return float(vals.mean()) if vals.size else 1.0


def parse_span(text: str, what: str, low: int = 0) -> tuple[int, int]:
    """'A:B' -> (A, B) with ``low`` <= A <= B; ``what`` names the option in the error."""
    try:
        a, b = (int(v) for v in text.split(":"))
    except ValueError:
        raise UserError(f"{what} {text!r} must look like A:B (two whole numbers)") from None
    if not low <= a <= b:
        raise UserError(f"{what} {text!r} needs {low} <= A <= B")
    return a, b


def parse_range(text: str, n: int) -> tuple[int, int]:
    """'A:B' -> (A, B), inclusive 0-based frames, checked against a clip of n frames."""
    a, b = parse_span(text, "target range")
    if b >= n:
        raise UserError(f"target range {a}:{b} must lie within frames 0:{n - 1} with A <= B")
    return a, b


def range_penalty(n: int, start: int, end: int, weight: float, unit: float) -> np.ndarray:
    """The cost of landing on frame j for a target range S = start..end: zero inside, and
    ``weight * unit * (1 + distance(j, S) / |S|)`` outside.

    A deliberate variant of the plain ``w * distance(j, S)``: with that, one frame outside costs
    next to nothing and the chain drifts along S's edges; the constant step makes every landing
    outside cost at least ``w`` mean jumps, and the slope still gives every frame outside a
    gradient back in. ``unit`` (the mean cost) makes ``weight`` independent of the clip.
    """
    if not weight > 0:
        raise UserError(f"the target weight must be positive (got {weight}); 4 is the default")
    j = np.arange(n)
    dist = np.maximum(start - j, 0) + np.maximum(j - end, 0)
    span = max(end - start + 1, 1)
    return np.where(dist > 0, weight * unit * (1.0 + dist / span), 0.0)
