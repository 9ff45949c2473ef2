"""The visitor's side of a tick: what the controls say, and whether a visitor is there.

The stick, trigger and buttons come from the game controller, OSC's stick where it speaks and
a MIDI controller's knobs, faders and pads, merged into one steering; any of them moving counts
as a visitor at the controls for ``[attract] idle_seconds``. A visitor's button or the camera's
motion asks for a recording, which is started while the gallery is open and the camera
connected, not recording and not out of disk, and ``[recording] cooldown_seconds`` after the
last one (the page's record button counts as one too).
"""
from __future__ import annotations

import logging

from installation.controllers import Steering

log = logging.getLogger(__name__)


class VisitorInput:
    def __init__(self, idle_seconds: float, cooldown_seconds: float):
        self.idle_seconds = idle_seconds
        self.cooldown_seconds = cooldown_seconds
        self.last_input = -1e9
        self.last_recording = -1e9

    def poll(self, parts, now: float) -> Steering:
        """This tick's steering from every control the gallery has (``parts``: the assembled
        parts' controller, mapper, OSC and MIDI)."""
        steering = parts.osc.steer(parts.mapper.update(parts.controller.poll()))
        if parts.midi is not None:
            parts.midi.poll()
            steering = parts.midi.controls.steer(steering)
        if steering.vector is not None or steering.jump_rate > 0 or steering.events:
            self.last_input = now
        return steering

    def present(self, now: float) -> bool:
        """Whether somebody touched the controls within the idle time."""
        return now - self.last_input < self.idle_seconds

    def request_recording(self, camera, gallery_open: bool, now: float, why: str) -> None:
        """Start a recording (``why``: button, motion) if the gallery and the camera allow it
        and the cooldown is over; otherwise nothing."""
        if not gallery_open or camera.recording or not camera.connected or camera.disk_full:
            return
        if now - self.last_recording < self.cooldown_seconds:
            return
        self.last_recording = now
        log.info("recording requested (%s)", why)
        camera.request_recording()

    def check_controller(self, controller, supervision, board) -> None:
        """The controller's reader thread has a heartbeat too: a dead or hung one is replaced
        (the visitor sees a neutral stick for a moment, never a frozen one)."""
        after = supervision.heartbeat_seconds
        if controller.stalled(after):
            log.warning("controller input stalled (no turn for %.0f s); restarting it", after,
                        extra={"part": "input"})
            board.record_restart("input")
            controller.restart()
