"""Helpers for the runtime tests: configs on fixtures, controller recordings, played sequences."""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

from installation.runtime.assemble import GalleryParts
from installation.runtime.config import GalleryConfig, parse_config


def gallery_config(tmp: Path, camera: str, **sections) -> GalleryConfig:
    """A headless gallery config on ``camera``, writing everything under ``tmp``; keyword
    arguments override whole sections as TOML text (e.g. recording='seconds = 3')."""
    base = {
        "camera": f'source = "{camera}"',
        "library": f'store = "{tmp / "library"}"',
        "recording": "seconds = 4\ntrigger = \"motion\"\ncooldown_seconds = 600",
        "display": f'output = "video"\nsize = [160, 120]\npath = "{tmp / "out.avi"}"',
        "controller": 'device = "none"',
        "attract": "clip_seconds = 5\ncrossfade_seconds = 0.5\nidle_seconds = 60",
        "status": 'listen = "127.0.0.1:0"',
        "logging": f'path = "{tmp / "log.jsonl"}"',
        "supervision": "heartbeat_seconds = 2\nrestart_backoff_max = 1",
    }
    base.update(sections)
    text = "\n".join(f"[{name}]\n{body}\n" for name, body in base.items())
    return parse_config(text, "<test config>")


class Unbuilt:
    """A part a unit test did not build: touching it fails, naming the part."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attribute: str):
        raise AssertionError(f"the test built no {self._name} part (asked for .{attribute})")


def some_parts(**built) -> GalleryParts:
    """A :class:`GalleryParts` of the parts a unit test built; any other part is
    :class:`Unbuilt`, so a test that leans on a part it did not build fails loudly."""
    names = [f.name for f in dataclasses.fields(GalleryParts)]
    unknown = set(built) - set(names)
    assert not unknown, f"GalleryParts has no {', '.join(sorted(unknown))}"
    return GalleryParts(**{name: built.get(name, Unbuilt(name)) for name in names})


def controller_recording(path: Path, seconds: float, stick_at) -> Path:
    """A DS4 recording made with the fixture generator; ``stick_at(t)`` -> {axis: 0..255}."""
    import make_controller_fixtures as mcf

    mcf._recording(seconds, stick_at, seed=7).save(path)
    return path


@dataclass
class Played:
    """What the gallery showed: (seconds since start, clip id, frame of the first region)."""

    rows: list[tuple[float, str | None, int | None]] = field(default_factory=list)
    start: float = field(default_factory=time.monotonic)

    def __call__(self, gallery) -> None:
        show = gallery.show
        self.rows.append((time.monotonic() - self.start, show.clip_id if show else None,
                          show.shown[-1] if show and show.shown else None))


HANG = 180.0  # a run that ends on a condition: only a hang gets this far, however loaded


def until(done, each=None):
    """An ``on_frame`` that ends the gallery's run once ``done(gallery)`` holds (after calling
    ``each``, if given): a test waits for what it asserts, not for a fixed wall-clock time that
    a loaded machine cannot keep."""
    def on_frame(gallery) -> None:
        if each is not None:
            each(gallery)
        if done(gallery):
            gallery.stop_requested.set()
    return on_frame
