"""The sections that tie the runtime into a show's rig: ``[audio]``, ``[midi]`` and ``[sync]``.

Apart from the other sections because they belong together: each names something outside
this machine (a sound card, a MIDI controller, the other runtimes of a wall) that may be
missing on the day, which is a line in the log, never a refusal; only what cannot be right on
any day is refused here, at load: a viewport outside its canvas, a MIDI mapping onto an unknown
target, a follower without a port to listen on.
"""
from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import Field, Strict, field_validator, model_validator

from installation.runtime.config.network import parse_listen
from installation.runtime.config.values import MAX_SIDE, FilePath, Section, keyed_error, toml_value

MIDI_TARGETS = ("stick_x", "stick_y", "trigger", "next", "record", "attract")
MIDI_CONTROL = re.compile(r"(cc|note):(1[0-6]|[1-9]):(12[0-7]|1[01][0-9]|[1-9]?[0-9])")
Side = Annotated[int, Field(gt=0, le=4 * MAX_SIDE)]
Coordinate = Annotated[int, Field(ge=0, le=4 * MAX_SIDE)]


class AudioSection(Section):
    # beats from the sound card: "none", "default" (the system's input) or a device's name
    input: str = Field("none", min_length=1)


class MidiSection(Section):
    # "none", "auto" (the first input port, and any that appears later), a port's name (or part
    # of it), or "replay:FILE" (a recorded performance, played as a device would)
    port: str = Field("none", min_length=1)
    # target -> control, e.g. stick_x = "cc:1:21", next = "note:10:36" (channel 1-16, number
    # 0-127); MIDI learn on the technician's page writes this table
    map: dict[str, str] = Field(default_factory=dict)

    @field_validator("map")
    @classmethod
    def _map(cls, value: dict[str, str]) -> dict[str, str]:
        for target, control in value.items():
            if target not in MIDI_TARGETS:
                raise ValueError(f"{target}: unknown target; use {', '.join(MIDI_TARGETS)}")
            if not isinstance(control, str) or not MIDI_CONTROL.fullmatch(control):
                raise ValueError(f"{target} = {toml_value(control)}: write \"cc:CHANNEL:NUMBER\" "
                                 "or \"note:CHANNEL:NUMBER\" (channel 1-16, number 0-127)")
        return value


class SyncSection(Section):
    """Many runtimes, one canvas: the leader owns the camera, the clip choice, the controller
    and the seed and sends each frame; followers present the same frames in their viewport."""
    role: Literal["none", "leader", "follower"] = "none"
    # the leader: the followers it sends to (HOST:PORT); a follower: the leaders it accepts
    peers: list[str] = []
    listen: str | None = None  # a follower's HOST:PORT for the leader's frames
    canvas: Annotated[tuple[Side, Side], Strict(False)] | None = None  # None: display.size
    viewport: Annotated[tuple[Coordinate, Coordinate, Side, Side], Strict(False)] | None = None
    lost_seconds: float = Field(0.5, gt=0)  # no frame from the leader this long: it is lost
    frame_log: FilePath | None = None  # one JSON line per presented frame (lockstep checks)

    @field_validator("peers")
    @classmethod
    def _peers(cls, value: list[str]) -> list[str]:
        for peer in value:
            parse_listen(peer)  # a ValueError that says what to write
        return value

    @model_validator(mode="after")
    def _fits(self) -> "SyncSection":
        if self.role == "leader" and not self.peers:
            raise keyed_error("peers", "a leader sends to its followers; list them as "
                                       "[\"HOST:PORT\", ...]")
        if self.role == "follower" and self.listen is None:
            raise keyed_error("listen", "a follower listens for its leader; give a HOST:PORT "
                                        "such as \"0.0.0.0:9100\"")
        if self.listen is not None:
            try:
                parse_listen(self.listen)
            except ValueError as exc:
                raise keyed_error("listen", str(exc)) from None
        if self.viewport is not None and self.canvas is None:
            raise keyed_error("canvas", "a viewport is a part of a canvas; give canvas = [W, H]")
        problem = viewport_problem(self.viewport, self.canvas)
        if problem:
            raise keyed_error("viewport", problem)
        return self

    def region(self, size: tuple[int, int]) -> tuple[int, int, int, int]:
        """This runtime's viewport (x, y, w, h) of the canvas; the whole canvas (``size``, the
        display's, when none is given) without one."""
        canvas = self.canvas or size
        return self.viewport or (0, 0, canvas[0], canvas[1])


def viewport_problem(viewport, canvas) -> str | None:
    """Why a viewport cannot be shown from its canvas, or None."""
    if viewport is None:
        return None
    x, y, w, h = viewport
    cw, ch = canvas
    if x + w > cw or y + h > ch:
        return (f"[{x}, {y}, {w}, {h}] reaches past the canvas [{cw}, {ch}] (to {x + w} x "
                f"{y + h}); keep x + w <= {cw} and y + h <= {ch}")
    return None
