"""A clock for tests that moves only when something sleeps on it or the test moves it, so a
paced component can be checked for its schedule without depending on how busy the machine is."""
from __future__ import annotations


class FakeClock:
    """Seconds on ``now``; ``sleep(s)`` records the request and advances the clock by it."""

    def __init__(self, start: float = 100.0):
        self.now = start
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds
