"""From a :class:`ControlState` to what the video-texture core is asked to do: :class:`Steering`.

Kept as plain data so that the core needs nothing from this package but the value:

* ``mode``: 'direction' (the stick is the desired direction of motion u) or 'range' (the stick
  picks the target position in the clip).
* ``vector``: the first stick (config ``stick``, default X, Y) as (x, y) in [-1, 1], image
  convention (x right, y down, like optical flow), length at most 1; ``None`` while the stick
  rests inside the radial dead zone (and the hat, if ``hat_steers``, is centred). None means
  "no control": the core plays unconstrained.
* ``jump_rate``: the trigger, 0 released .. 1 fully pressed: how much more often the texture
  should jump than its default (the core decides what 1 means).
* ``events``: actions whose button went down since the previous update ('next_clip',
  'loop_mode', 'record'): edge-triggered, so holding a button fires once. A press and release
  that both fall between two updates are not seen; update at least at the frame rate.

The defaults fit a DualShock 4 (Cross = Button 2, Circle = 3, Triangle = 4, R2 = Ry) and most
HID gamepads closely enough; the config may name other fields, and a list of names means
"the first one this controller has".
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

from installation.controllers.state import ControlState
from installation.controllers.usages import is_usage_name
from installation.errors import UserError

MODES = ("direction", "range")
ACTIONS = ("next_clip", "loop_mode", "record")


@dataclass(frozen=True)
class Steering:
    mode: str = "direction"
    vector: tuple[float, float] | None = None
    jump_rate: float = 0.0
    events: tuple[str, ...] = ()

    @classmethod
    def neutral(cls, mode: str = "direction") -> "Steering":
        return cls(mode=mode)

    @property
    def heading(self) -> tuple[float, float] | None:
        """The stick as a unit (right, forward) for a walker on the ground, or None at rest:
        screen y points down, so pushing the stick up is forward."""
        if self.vector is None:
            return None
        n = math.hypot(*self.vector)
        return (self.vector[0] / n, -self.vector[1] / n)


def _names(value: Any) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        return (value,)
    return tuple(str(v) for v in value)


@dataclass(frozen=True)
class ControlMapping:
    """The config section that says which control does what. ``from_dict`` takes the plain
    dict of a config file (unknown keys are an error, so a typo does not pass silently)."""

    mode: str = "direction"
    stick: tuple[str, str] = ("X", "Y")
    trigger: tuple[str, ...] = ("Ry", "Rx")
    buttons: Mapping[str, tuple[str, ...]] = field(default_factory=lambda: MappingProxyType({
        "next_clip": ("Button 2",), "loop_mode": ("Button 3",), "record": ("Button 4",)}))
    axis_dead_zone: float = 0.08     # per axis, applied while normalising
    stick_dead_zone: float = 0.15    # radial, on the stick vector
    trigger_dead_zone: float = 0.05
    hat_steers: bool = True

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise UserError(f"control mode must be one of {', '.join(MODES)}, not {self.mode!r}")
        if len(self.stick) != 2:
            raise UserError(f"stick must name two axes (x, y), not {self.stick!r}")
        unknown = set(self.buttons) - set(ACTIONS)
        if unknown:
            raise UserError(f"unknown controller action(s) {sorted(unknown)}; "
                            f"known: {', '.join(ACTIONS)}")
        named = [*self.stick, *self.trigger, *(n for ns in self.buttons.values() for n in ns)]
        unknown_names = [n for n in named if not is_usage_name(n)]
        if unknown_names:
            raise UserError(f"no controller has a control named "
                            f"{', '.join(map(repr, unknown_names))}; use HID names such as "
                            "\"Button 2\", \"X\", \"Ry\" or \"Hat switch\"")
        for name in ("axis_dead_zone", "stick_dead_zone", "trigger_dead_zone"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise UserError(f"{name} must be in [0, 1)")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> "ControlMapping":
        d = dict(d or {})
        known = set(cls.__dataclass_fields__)
        extra = set(d) - known
        if extra:
            raise UserError(f"unknown controller mapping key(s) {sorted(extra)}; "
                            f"known: {', '.join(sorted(known))}")
        if "stick" in d:
            d["stick"] = tuple(d["stick"])
        if "trigger" in d:
            d["trigger"] = _names(d["trigger"])
        if "buttons" in d:
            merged = dict(cls().buttons)
            merged.update({k: _names(v) for k, v in dict(d["buttons"]).items()})
            d["buttons"] = MappingProxyType(merged)
        return cls(**d)

    def with_mode(self, mode: str | None) -> "ControlMapping":
        if mode is None or mode == self.mode:
            return self
        return dataclasses.replace(self, mode=mode)

    @property
    def unipolar_axes(self) -> tuple[str, ...]:
        """Axes that rest at one end (the trigger): normalised without a centre dead zone."""
        return self.trigger


class SteeringMapper:
    """Stateful only for the button edges; call :meth:`update` once per frame."""

    def __init__(self, mapping: ControlMapping | None = None, *, mode: str | None = None) -> None:
        self.mapping = (mapping or ControlMapping()).with_mode(mode)
        self._down: frozenset[str] = frozenset()

    @property
    def mode(self) -> str:
        return self.mapping.mode

    def vector(self, state: ControlState) -> tuple[float, float] | None:
        m = self.mapping
        x, y = state.axis(m.stick[0]), state.axis(m.stick[1])
        r = math.hypot(x, y)
        if r > m.stick_dead_zone:
            if r > 1.0:
                x, y = x / r, y / r
            return (x, y)
        if m.hat_steers and state.hat is not None:
            return state.hat
        return None

    def jump_rate(self, state: ControlState) -> float:
        m = self.mapping
        for name in m.trigger:
            if name in state.axes:
                v = (state.axes[name] + 1.0) / 2.0
                if v <= m.trigger_dead_zone:
                    return 0.0
                return min(1.0, (v - m.trigger_dead_zone) / (1.0 - m.trigger_dead_zone))
        return 0.0

    def update(self, state: ControlState) -> Steering:
        if not state.connected:
            self._down = frozenset()
            return Steering.neutral(self.mode)
        down = set()
        for action in ACTIONS:
            for name in self.mapping.buttons.get(action, ()):
                if state.pressed(name):
                    down.add(action)
        events = tuple(a for a in ACTIONS if a in down and a not in self._down)
        self._down = frozenset(down)
        return Steering(self.mode, self.vector(state), self.jump_rate(state), events)
