"""Decode time per controller report (the controller benchmark's decode part).

``decode_time_per_report()`` returns microseconds per report for three stages on the committed
DS4 fixture (64-byte report 1, 76 fields of which 21 are controls): the raw decode
(``ReportDescriptor.decode``), decode + normalise to a ``ControlState`` (``Normaliser.feed``),
and the whole replay path (``ControllerInput.poll`` reading the report player, decoding,
normalising). benchmarks/steering.py imports the function; run this file for a table.

    .venv/bin/python benchmarks/controller_decode.py
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from installation.controllers import (  # noqa: E402
    ManualClock,
    Normaliser,
    Recording,
    open_controller,
    parse_descriptor,
)

FIXTURE = ROOT / "fixtures" / "controllers" / "ds4_right_left.jsonl"


def _per_report(fn, reports, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for r in reports:
            fn(r)
        times.append((time.perf_counter() - t0) / len(reports))
    return statistics.median(times) * 1e6


def decode_time_per_report(recording: str | Path = FIXTURE, repeats: int = 7) -> dict[str, float]:
    """Median microseconds per report: {'decode': .., 'normalise': .., 'replay_poll': ..}."""
    rec = Recording.load(recording)
    reports = [r for _, r in rec.reports]
    desc = parse_descriptor(rec.descriptor)
    norm = Normaliser(desc)
    out = {"decode": _per_report(desc.decode, reports, repeats),
           "normalise": _per_report(norm.feed, reports, repeats)}
    polls = []
    for _ in range(repeats):
        clock = ManualClock()
        ctl = open_controller(f"replay:{recording}", clock=clock)
        ctl.poll()
        clock.set(rec.duration + 1.0)          # everything due at once: one poll drains all
        t0 = time.perf_counter()
        ctl.poll()
        dt = time.perf_counter() - t0
        polls.append(dt / max(1, ctl.reports_read - 1))
    out["replay_poll"] = statistics.median(polls) * 1e6
    out["reports"] = float(len(reports))
    return out


def main() -> int:
    r = decode_time_per_report()
    print(f"controller decode, DS4 USB report 1 (64 bytes), {int(r['reports'])} reports, "
          "median of 7")
    print(f"{'stage':<14}{'us/report':>10}")
    for k in ("decode", "normalise", "replay_poll"):
        print(f"{k:<14}{r[k]:>10.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
