"""``installation controllers``: listing (also with none) and --record to JSON Lines."""
from __future__ import annotations

import time
import types
from pathlib import Path

import pytest

from installation import cli
from installation.commands import controllers as command
from installation.controllers import (
    HidapiSource,
    ManualClock,
    RealTimeClock,
    Recording,
    ReportPlayer,
    parse_descriptor,
)

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "controllers" / "ds4_right_left.jsonl"


def _fake_source(present=True, clock=None):
    """One DS4 at /dev/hidraw4 playing the fixture recording on ``clock`` (the wall clock by
    default; a ManualClock it advances itself when the command waits on a read)."""
    rec = Recording.load(FIXTURE)
    clock = clock or RealTimeClock()
    sleep = clock.advance if isinstance(clock, ManualClock) else time.sleep

    class Dev(ReportPlayer):
        def __init__(self):
            pass

        def open_path(self, path):
            ReportPlayer.__init__(self, rec, clock, sleep=sleep)

    def enumerate_(vid=0, pid=0):
        if not present:
            return []
        return [{"path": b"/dev/hidraw4", "vendor_id": 0x054C, "product_id": 0x05C4,
                 "usage_page": 1, "usage": 5, "product_string": "Wireless Controller"}]

    return HidapiSource(types.SimpleNamespace(__name__="fakehid", enumerate=enumerate_, device=Dev))


def test_registered():
    assert "installation.commands.controllers" in cli.COMMAND_MODULES


def test_list_none(monkeypatch, capsys):
    monkeypatch.setattr(command, "_source", lambda backend: _fake_source(present=False))
    assert cli.main(["controllers"]) == 0
    assert "no game controllers found" in capsys.readouterr().out


def test_list_real_backend_runs(capsys):
    assert cli.main(["controllers"]) in (0, 2)       # 2 only where hidapi is not installed


def test_list_one(monkeypatch, capsys):
    monkeypatch.setattr(command, "_source", lambda backend: _fake_source())
    assert cli.main(["controllers"]) == 0
    out = capsys.readouterr().out
    assert "/dev/hidraw4" in out and "054c:05c4" in out and "Game Pad" in out


def test_record(monkeypatch, tmp_path, capsys):
    clock = ManualClock()  # the device's time and the command's: it moves when a read waits
    monkeypatch.setattr(command, "_source", lambda backend: _fake_source(clock=clock))
    monkeypatch.setattr(command, "clock", clock)
    out = tmp_path / "rec.jsonl"
    assert cli.main(["controllers", "--record", str(out), "--seconds", "0.7"]) == 0
    rec = Recording.load(out)
    assert rec.vendor_id == 0x054C and rec.product == "Wireless Controller"
    source = Recording.load(FIXTURE)
    assert rec.descriptor == source.descriptor
    # every report of the 0.7 s, one due at the very end included (the last read waits for it)
    expected = [(t, r) for t, r in source.reports if t <= 0.7 + 1e-9]
    assert len(rec.reports) == len(expected) > 25
    assert [t for t, _ in rec.reports] == pytest.approx([t for t, _ in expected], abs=1e-6)
    assert [r for _, r in rec.reports] == [r for _, r in expected]
    assert parse_descriptor(rec.descriptor).decode(rec.reports[-1][1])["X"] > 200
    assert f"{len(expected)} reports written to {out}" in capsys.readouterr().err


def test_record_without_controller_is_a_clear_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(command, "_source", lambda backend: _fake_source(present=False))
    assert cli.main(["controllers", "--record", str(tmp_path / "x.jsonl"), "--seconds", "1"]) == 2
    assert "no game controller found" in capsys.readouterr().err
    assert cli.main(["controllers", "--record", str(tmp_path / "x.jsonl"),
                     "--device", "/dev/hidraw9"]) == 2


def test_decode_benchmark_function_runs():
    import controller_decode
    r = controller_decode.decode_time_per_report(repeats=1)
    assert r["reports"] > 100 and 0 < r["decode"] < 10_000 and 0 < r["replay_poll"] < 10_000
