"""The portrait's view from a game controller's stick: held, the camera swings round the
subject; let go, it drifts back.

The view eases towards its target by a first-order lag counted in frames (``settle`` seconds
at ``fps``), never in wall time: an offline render and a replayed recording give the same
views however fast they run, and a live one does not jump when a frame is late.
"""
from __future__ import annotations

import math

from installation.errors import UserError

REACH_DEGREES = (25.0, 15.0)  # yaw, pitch at the stick's full travel
SETTLE_SECONDS = 0.35  # the view covers 63% of the way to its target in this long


def parse_view(text: str) -> tuple[float, float]:
    """``--view YAW,PITCH`` in degrees, each within what the mesh can show (±60 yaw, ±45
    pitch: past that the camera looks along the picture's own plane)."""
    try:
        yaw, pitch = (float(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"--view {text!r} must look like YAW,PITCH (two numbers of degrees, "
                        "e.g. 12,-5)") from None
    if not (math.isfinite(yaw) and math.isfinite(pitch) and abs(yaw) <= 60 and
            abs(pitch) <= 45):
        raise UserError(f"--view {text!r}: yaw must lie within ±60 and pitch within ±45 "
                        "degrees")
    return yaw, pitch


class Orbit:
    """The view (yaw, pitch) degrees, frame by frame. ``rest`` is where it returns when the
    stick is let go (``--view``); the stick adds up to ``reach`` to it (right: yaw right, up:
    pitch up, as a stick on a DS4 reports y down)."""

    def __init__(self, fps: float, rest: tuple[float, float] = (0.0, 0.0),
                 reach: tuple[float, float] = REACH_DEGREES, settle: float = SETTLE_SECONDS):
        self.rest = (float(rest[0]), float(rest[1]))
        self.reach = reach
        self.view = self.rest
        self._ease = 1.0 - math.exp(-1.0 / (fps * settle))

    def step(self, stick: tuple[float, float] | None) -> tuple[float, float]:
        """The view of the next frame, for the stick (x right, y down, within the unit circle)
        or None when it is let go."""
        target = self.rest
        if stick is not None:
            target = (self.rest[0] + stick[0] * self.reach[0],
                      self.rest[1] - stick[1] * self.reach[1])
        self.view = tuple(v + (t - v) * self._ease for v, t in zip(self.view, target))
        return self.view
