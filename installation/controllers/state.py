"""From raw field values to a :class:`ControlState`: axes in [-1, 1], a hat direction, buttons.

Why a separate step: the descriptor parser says *where* the bits are; this module says what a
controller's values *mean* to the installation, the same way for every controller:

* Axes (Generic Desktop X .. Wheel, Simulation Controls) map the centre of their logical range to
  0 and its ends to -1 and +1, with a dead zone around the centre (rescaled so the output is
  continuous: just outside the dead zone is just above 0). Sticks are not perfectly centred at
  rest; without a dead zone an idle controller would steer. Axes named as *unipolar* (triggers,
  which rest at one end) get no dead zone at the centre.
  Coordinates stay in HID convention: +X is right, +Y is *down* (towards the player), the same
  as image coordinates and optical flow.
* The hat switch becomes a unit vector in the same convention (up is (0, -1)), from its physical
  range where the descriptor gives one (DS4: 0..315 degrees) and otherwise 360 / positions
  steps. A value outside the logical range is the null state, i.e. centred: ``None``.
* Buttons (the Button page, and D-pad usages) become booleans; an array of buttons marks the
  usages it lists as pressed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Iterable, Mapping

from installation.controllers import usages as U
from installation.controllers.descriptor import Field, ReportDescriptor

_EMPTY: Mapping = MappingProxyType({})


@dataclass(frozen=True)
class ControlState:
    """What the controller says right now. Immutable, so a reader thread can hand it over by
    assignment. ``axes`` in [-1, 1] by field name ('X', 'Y', 'Rz', ...), ``hat`` a unit (x, y)
    vector or None when centred, ``buttons`` every known button by name -> pressed."""

    axes: Mapping[str, float] = field(default_factory=lambda: _EMPTY)
    hat: tuple[float, float] | None = None
    buttons: Mapping[str, bool] = field(default_factory=lambda: _EMPTY)
    connected: bool = False

    @classmethod
    def neutral(cls) -> "ControlState":
        """No controller (or an unplugged one): nothing pressed, nothing deflected."""
        return _NEUTRAL

    def axis(self, name: str, default: float = 0.0) -> float:
        return self.axes.get(name, default)

    def pressed(self, name: str) -> bool:
        return self.buttons.get(name, False)

    @property
    def pressed_buttons(self) -> frozenset[str]:
        return frozenset(k for k, v in self.buttons.items() if v)


_NEUTRAL = ControlState()


def apply_dead_zone(value: float, dead_zone: float) -> float:
    """0 inside ``[-dead_zone, dead_zone]``, rescaled linearly to reach +-1 at the ends."""
    a = abs(value)
    if a <= dead_zone:
        return 0.0
    if dead_zone >= 1.0:
        return 0.0
    return math.copysign(min(1.0, (a - dead_zone) / (1.0 - dead_zone)), value)


def normalise_axis(raw: int, f: Field, dead_zone: float = 0.0) -> float:
    lo, hi = f.logical_min, f.logical_max
    if hi <= lo:
        return 0.0
    if f.null_state and not lo <= raw <= hi:
        return 0.0
    half = (hi - lo) / 2.0
    v = (raw - (lo + half)) / half
    v = -1.0 if v < -1.0 else 1.0 if v > 1.0 else v
    return apply_dead_zone(v, dead_zone) if dead_zone > 0 else v


def hat_direction(raw: int, f: Field) -> tuple[float, float] | None:
    """Unit vector (x right, y down) for a hat value; None for its null (centred) value."""
    lo, hi = f.logical_min, f.logical_max
    if hi < lo or not lo <= raw <= hi:
        return None
    positions = hi - lo + 1
    if f.physical_max > f.physical_min and positions > 1:
        step = (f.physical_max - f.physical_min) / (positions - 1)
        degrees = f.physical_min + (raw - lo) * step
    else:
        degrees = (raw - lo) * 360.0 / positions
    a = math.radians(degrees)
    return (round(math.sin(a), 12) + 0.0, round(-math.cos(a), 12) + 0.0)


def _is_axis(f: Field) -> bool:
    if f.is_array or f.bit_size < 2:
        return False
    return (f.usage_page == U.GENERIC_DESKTOP and f.usage in U.AXIS_USAGES) or \
        f.usage_page == U.SIMULATION


def _is_hat(f: Field) -> bool:
    return not f.is_array and f.usage_page == U.GENERIC_DESKTOP and f.usage == U.HAT_SWITCH


def _is_button(f: Field) -> bool:
    return f.usage_page == U.BUTTON or (f.usage_page == U.GENERIC_DESKTOP
                                        and f.usage in U.DPAD_USAGES)


@dataclass
class _Plan:
    axes: list[tuple[str, Field, float]] = field(default_factory=list)
    hat: tuple[str, Field] | None = None
    buttons: list[str] = field(default_factory=list)
    button_arrays: list[tuple[str, tuple[str, ...]]] = field(default_factory=list)
    decode: object = None


class Normaliser:
    """Turns input reports of one device into :class:`ControlState` values.

    It keeps the last value of every control across report ids, so a controller that sends
    sticks in one report and buttons in another still gives one complete state.
    """

    def __init__(self, descriptor: ReportDescriptor, *, dead_zone: float = 0.1,
                 unipolar: Iterable[str] = ()) -> None:
        self.descriptor = descriptor
        self.dead_zone = dead_zone
        self.unipolar = frozenset(unipolar)
        self._plans: dict[int | None, _Plan] = {}
        axes: dict[str, float] = {}
        buttons: dict[str, bool] = {}
        for rid, report in descriptor.input_reports.items():
            plan = _Plan()
            for f in report.fields:
                if _is_hat(f):
                    plan.hat = plan.hat or (f.name, f)
                elif _is_axis(f):
                    dz = 0.0 if f.name in self.unipolar else dead_zone
                    plan.axes.append((f.name, f, dz))
                    axes[f.name] = -1.0 if f.name in self.unipolar else 0.0
                elif _is_button(f):
                    if f.is_array:
                        names = tuple(U.full_usage_name(u) for u in f.usages if u & 0xFFFF)
                        plan.button_arrays.append((f.name, names))
                        buttons.update(dict.fromkeys(names, False))
                    else:
                        plan.buttons.append(f.name)
                        buttons[f.name] = False
            if plan.axes or plan.hat or plan.buttons or plan.button_arrays:
                wanted = [n for n, _, _ in plan.axes] + plan.buttons + \
                    [n for n, _ in plan.button_arrays] + ([plan.hat[0]] if plan.hat else [])
                plan.decode = report.decoder(wanted)
                self._plans[rid] = plan
        self._axes = axes
        self._hat: tuple[float, float] | None = None
        self._buttons = buttons
        self.state = ControlState(MappingProxyType(dict(axes)), None,
                                  MappingProxyType(dict(buttons)), True)

    @property
    def is_game_controller(self) -> bool:
        return bool(self._plans)

    def feed(self, data: bytes | bytearray) -> ControlState:
        """Take one report as read from the device; returns (and keeps) the new state."""
        return self.snapshot() if self.apply(data) else self.state

    def snapshot(self) -> ControlState:
        """The state after the reports applied so far (kept as ``state``)."""
        self.state = ControlState(MappingProxyType(dict(self._axes)), self._hat,
                                  MappingProxyType(dict(self._buttons)), True)
        return self.state

    def apply(self, data: bytes | bytearray) -> bool:
        """Take one report into the controls without building a state (a drain of many
        reports builds one at the end); False for a report we do not steer with."""
        rid = data[0] if self.descriptor.numbered and data else None
        plan = self._plans.get(rid)
        if plan is None:
            return False                     # a report we do not steer with (vendor, battery)
        raw = plan.decode(data)  # type: ignore[operator]
        for name, f, dz in plan.axes:
            if name in raw:
                self._axes[name] = normalise_axis(raw[name], f, dz)  # type: ignore[arg-type]
        if plan.hat is not None and plan.hat[0] in raw:
            self._hat = hat_direction(raw[plan.hat[0]], plan.hat[1])  # type: ignore[arg-type]
        for name in plan.buttons:
            if name in raw:
                self._buttons[name] = bool(raw[name])
        for name, names in plan.button_arrays:
            if name in raw:
                active = raw[name]
                for n in names:
                    self._buttons[n] = n in active   # type: ignore[operator]
        return True
