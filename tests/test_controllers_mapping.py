"""Controls -> Steering: stick vector per mode, trigger -> jump rate, edge-triggered buttons."""
from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import pytest

from installation.controllers import (
    ControlMapping,
    ControlState,
    ManualClock,
    Steering,
    SteeringMapper,
    open_controller,
)

BUTTONS = (Path(__file__).resolve().parents[1] / "fixtures" / "controllers"
           / "ds4_buttons_trigger.jsonl")


def _state(axes=None, buttons=None, hat=None, connected=True):
    return ControlState(MappingProxyType(dict(axes or {})), hat,
                        MappingProxyType(dict(buttons or {})), connected)


def test_defaults_and_from_dict():
    m = ControlMapping()
    assert m.mode == "direction" and m.stick == ("X", "Y")
    c = ControlMapping.from_dict({"mode": "range", "stick": ["Z", "Rz"], "trigger": "Rx",
                                  "buttons": {"record": ["Button 9", "Button 10"]}})
    assert c.mode == "range" and c.stick == ("Z", "Rz") and c.trigger == ("Rx",)
    assert c.buttons["record"] == ("Button 9", "Button 10")
    assert c.buttons["next_clip"] == ("Button 2",)
    with pytest.raises(ValueError, match="unknown controller mapping key"):
        ControlMapping.from_dict({"stik": ["X", "Y"]})
    with pytest.raises(ValueError, match="mode"):
        ControlMapping.from_dict({"mode": "speed"})
    with pytest.raises(ValueError, match="action"):
        ControlMapping.from_dict({"buttons": {"explode": "Button 1"}})
    assert ControlMapping.from_dict(None) == ControlMapping()


def test_vector_dead_zone_clip_and_hat():
    m = SteeringMapper()
    assert m.update(_state({"X": 0.1, "Y": 0.05})).vector is None
    assert m.update(_state({"X": 0.5, "Y": -0.5})).vector == (0.5, -0.5)
    v = m.update(_state({"X": 1.0, "Y": 1.0})).vector
    assert v == pytest.approx((2 ** -0.5, 2 ** -0.5))
    assert m.update(_state({"X": 0.0}, hat=(0.0, -1.0))).vector == (0.0, -1.0)
    no_hat = SteeringMapper(ControlMapping(hat_steers=False))
    assert no_hat.update(_state({"X": 0.0}, hat=(0.0, -1.0))).vector is None


def test_mode_override_and_neutral_when_disconnected():
    m = SteeringMapper(ControlMapping(mode="direction"), mode="range")
    assert m.mode == "range"
    s = m.update(ControlState.neutral())
    assert s == Steering.neutral("range") and s.vector is None and s.jump_rate == 0.0


def test_events_are_edge_triggered():
    m = SteeringMapper()
    assert m.update(_state(buttons={"Button 2": True})).events == ("next_clip",)
    assert m.update(_state(buttons={"Button 2": True})).events == ()
    assert m.update(_state(buttons={"Button 2": False})).events == ()
    events = m.update(_state(buttons={"Button 2": True, "Button 4": True})).events
    assert events == ("next_clip", "record")
    m.update(ControlState.neutral())                              # unplugged while held
    assert m.update(_state(buttons={"Button 2": True})).events == ("next_clip",)


def test_buttons_and_trigger_fixture_through_replay():
    clock = ManualClock()
    ctl = open_controller(f"replay:{BUTTONS}", clock=clock)
    m = SteeringMapper()
    events, rates = [], {}
    for k in range(0, 4 * 60 + 1):
        clock.set(k / 60)
        s = m.update(ctl.poll())
        events += [(round(k / 60, 2), e) for e in s.events]
        rates[k] = s.jump_rate
    assert [e for _, e in events] == ["next_clip", "loop_mode", "record"]
    assert [t for t, _ in events] == pytest.approx([2.2, 2.6, 3.0], abs=0.03)
    assert rates[0] == 0.0 and rates[60] == pytest.approx(0.47, abs=0.05) and rates[100] == 1.0
    assert rates[125] == 0.0
