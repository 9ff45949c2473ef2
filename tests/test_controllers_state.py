"""Normalisation: axes to [-1, 1] with a dead zone, the hat to a direction, buttons to booleans."""
from __future__ import annotations

import math

import pytest

from installation.controllers.parser import parse_descriptor
from installation.controllers.state import (
    ControlState,
    Normaliser,
    apply_dead_zone,
    hat_direction,
    normalise_axis,
)
from test_controllers_descriptor import MULTI_REPORT, ODD_WIDTHS, PAD_16BIT


def test_neutral_state():
    s = ControlState.neutral()
    assert not s.connected and s.hat is None and s.axis("X") == 0.0 and not s.pressed("Button 1")
    assert s == ControlState() and s.pressed_buttons == frozenset()


def test_axis_range_and_dead_zone():
    rep = parse_descriptor(PAD_16BIT).input_reports[None]
    x, rx, z = rep.field("X"), rep.field("Rx"), rep.field("Z")
    assert normalise_axis(0, x) == -1.0 and normalise_axis(65535, x) == 1.0
    assert abs(normalise_axis(32768, x)) < 1e-4
    assert normalise_axis(32768, x, dead_zone=0.1) == 0.0
    assert normalise_axis(-32768, rx) == -1.0 and normalise_axis(32767, rx) == 1.0
    assert normalise_axis(0, z) == 0.0 and normalise_axis(-127, z) == -1.0
    # continuous at the edge of the dead zone, full scale at the ends
    assert apply_dead_zone(0.1000001, 0.1) == pytest.approx(0.0, abs=1e-5)
    assert apply_dead_zone(-1.0, 0.1) == -1.0 and apply_dead_zone(0.55, 0.1) == pytest.approx(0.5)


@pytest.mark.parametrize("raw,vec", [(0, (0, -1)), (1, (math.sqrt(.5), -math.sqrt(.5))),
                                     (2, (1, 0)), (4, (0, 1)), (6, (-1, 0)),
                                     (7, (-math.sqrt(.5), -math.sqrt(.5)))])
def test_hat_8_positions(raw, vec):
    hat = parse_descriptor(PAD_16BIT).input_reports[None].field("Hat switch")
    assert hat_direction(raw, hat) == pytest.approx(vec)


def test_hat_4_positions_and_null():
    hat = parse_descriptor(MULTI_REPORT).input_reports[1].field("Hat switch")
    assert [hat_direction(v, hat) for v in range(4)] == [(0, -1), (1, 0), (0, 1), (-1, 0)]
    assert hat_direction(4, hat) is None and hat_direction(15, hat) is None
    odd = parse_descriptor(ODD_WIDTHS).input_reports[None].field("Hat switch")
    assert hat_direction(1, odd) == (1, 0) and hat_direction(8, odd) is None   # no physical range


def test_normaliser_merges_reports_and_buttons():
    desc = parse_descriptor(MULTI_REPORT)
    n = Normaliser(desc, dead_zone=0.05)
    r1, r2, r3 = (desc.input_reports[i] for i in (1, 2, 3))
    n.feed(r1.encode({"X": 255, "Y": 128, "Hat switch": 1, "Throttle": -100}))
    s = n.feed(r2.encode({"Button 2": 1, "Button 16": 1, "Rz": 1023, "Z": -512}))
    assert s.connected and s.axis("X") == 1.0 and s.axis("Y") == 0.0 and s.hat == (1, 0)
    assert s.axis("Throttle") == -1.0 and s.axis("Rz") == 1.0 and s.axis("Z") == -1.0
    assert s.pressed("Button 2") and s.pressed("Button 16") and not s.pressed("Button 1")
    s = n.feed(r3.encode({"Button array": ["Button 20"]}))
    assert s.pressed("Button 20") and s.axis("X") == 1.0 and s.hat == (1, 0)  # others kept
    assert not s.pressed("Button 2")        # the array in report 3 now says Button 2 is up
    s = n.feed(r3.encode({"Button array": []}))
    assert not s.pressed("Button 20")
    s = n.feed(bytes([9, 1, 2]))                                  # unknown id: unchanged
    assert s.axis("X") == 1.0
    assert isinstance(s.buttons["Button 1"], bool)


def test_unipolar_axis_has_no_centre_dead_zone():
    desc = parse_descriptor(PAD_16BIT)
    n = Normaliser(desc, dead_zone=0.2, unipolar=["Ry"])
    rep = desc.input_reports[None]
    s = n.feed(rep.encode({"Rx": 100, "Ry": 100}))
    assert s.axis("Rx") == 0.0 and s.axis("Ry") == pytest.approx((100 + 0.5) / 32767.5)
