"""Opening the controller a spec names (:func:`open_controller`): one opener per kind of spec in
one table (:data:`OPENERS`), as ``capture/registry.py`` names its sources, so a new kind is one
entry and not one more branch; the hidapi backend is imported only when a spec names a device.

Beside the openers, the two sources that are not a device: :class:`NullSource` (``none``, and
``auto`` without hidapi) and :class:`PendingReplaySource` (a replay whose file is not there yet).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from capture.errors import BackendNotInstalled
from installation.controllers.device_spec import (
    ControllerSpec,
    ControllerSpecError,
    parse_controller_spec,
)
from installation.controllers.hidapi import DeviceInfo, HidapiSource, auto_source, load_backend
from installation.controllers.input import ControllerEvent, ControllerInput
from installation.controllers.mapping import ControlMapping
from installation.controllers.recording import (
    ControllerReplaySource,
    RealTimeClock,
    Recording,
    RecordingError,
)

log = logging.getLogger(__name__)


class NullSource:
    """No devices ever: the ``none`` controller, and the fallback without hidapi."""

    name = "none"

    def enumerate(self) -> list[DeviceInfo]:
        return []

    def open(self, info: DeviceInfo):
        raise OSError("no controller")


class PendingReplaySource:
    """A replay whose recording is not readable (yet): no device until it is, like a controller
    not plugged in. The installation starts without it and picks it up once the file is there;
    the problem is logged once per distinct message."""

    name = "replay"

    def __init__(self, file: Path, make: Callable[[Recording], ControllerReplaySource]) -> None:
        self.file, self.make = file, make
        self.source: ControllerReplaySource | None = None
        self._said = ""

    def enumerate(self) -> list[DeviceInfo]:
        if self.source is None:
            try:
                self.source = self.make(Recording.load(self.file))
            except RecordingError as exc:
                if str(exc) != self._said:
                    log.warning("controller: %s; waiting for it", exc)
                    self._said = str(exc)
                return []
        return self.source.enumerate()

    def open(self, info: DeviceInfo):
        if self.source is None:
            raise OSError(f"no controller recording at {self.file}")
        return self.source.open(info)


def open_controller(spec: str | None = "auto", *, clock: Callable[[], float] | None = None,
                    mapping: ControlMapping | None = None, threaded: bool | None = None,
                    unplug: Iterable[tuple[float, float]] = (), loop: bool = False,
                    sleep: Callable[[float], None] = time.sleep, wait_for_file: bool = False,
                    on_event: Callable[[ControllerEvent], None] | None = None) -> ControllerInput:
    """The controller named by a ``--controller`` value.

    * ``None`` / ``'none'``: no controller, always neutral.
    * ``'auto'``: the first game controller hidapi finds, with hot-plug (neutral, and a warning
      in the log, when hidapi is not installed).
    * ``'hidraw:/dev/hidrawN'``: that device node only, with hot-plug.
    * ``'replay:FILE'``: a recording played by the same decoding path. ``clock`` gives the
      recording time (default: real time from now; ``synth`` passes ``lambda: frame / fps``);
      ``unplug`` simulates unplugged intervals, ``loop`` repeats the recording. A missing or
      bad file is a :class:`RecordingError`, or with ``wait_for_file`` (the installation, which
      starts without a missing device) no controller until the file can be read.

    Live controllers are read in a background thread (``threaded`` defaults to True for them,
    False for a replay, so that a replay driven by an injected clock is deterministic).
    """
    mapping = mapping or ControlMapping()
    parsed = parse_controller_spec(spec)
    opener = OPENERS.get(parsed.kind)
    if opener is None:
        raise ControllerSpecError(f"no way to open a {parsed.kind!r} controller")
    return opener(parsed, _Opening(
        clock, threaded, tuple(unplug), loop, sleep, wait_for_file,
        dict(dead_zone=mapping.axis_dead_zone, unipolar=mapping.unipolar_axes, on_event=on_event)))


@dataclass(frozen=True)
class _Opening:
    """What :func:`open_controller` was asked besides the spec; ``kw`` goes to the input."""

    clock: Callable[[], float] | None
    threaded: bool | None
    unplug: tuple[tuple[float, float], ...]
    loop: bool
    sleep: Callable[[float], None]
    wait_for_file: bool
    kw: dict


def _open_none(spec: ControllerSpec, o: _Opening) -> ControllerInput:
    return ControllerInput(NullSource(), clock=o.clock or time.monotonic, **o.kw)


def _open_device(spec: ControllerSpec, o: _Opening) -> ControllerInput:
    """``auto`` (the first game controller, hidraw then libusb) or ``hidraw:PATH``; neutral,
    with a warning, where no hidapi backend is installed."""
    path = spec.argument if spec.kind == "hidraw" else None
    try:  # a named device: whichever backend imports; auto: hidraw, then libusb
        source = HidapiSource(load_backend()) if path else auto_source()
    except BackendNotInstalled as exc:
        log.warning("controller: %s; running without one", exc)
        return _open_none(spec, o)
    ctl = ControllerInput(source, path=path, clock=o.clock or time.monotonic, **o.kw)
    return ctl.start() if o.threaded in (None, True) else ctl


def _open_replay(spec: ControllerSpec, o: _Opening) -> ControllerInput:
    file, clock = spec.file, o.clock or RealTimeClock()

    def replay(recording: Recording) -> ControllerReplaySource:
        return ControllerReplaySource(recording, clock, unplug=o.unplug, sleep=o.sleep,
                                      loop=o.loop, path=f"replay:{file}")

    source = (PendingReplaySource(file, replay) if o.wait_for_file
              else replay(Recording.load(file)))
    ctl = ControllerInput(source, clock=clock, **o.kw)
    return ctl.start() if o.threaded else ctl


def _refuse_midi(spec: ControllerSpec, o: _Opening) -> ControllerInput:
    raise ControllerSpecError(f"midi:replay:{spec.argument}: a MIDI performance steers synth; "
                              f"the installation plays one from its config: [midi] port = "
                              f"\"replay:{spec.argument}\"")


# Each kind of spec (device_spec.KINDS) and what opens it, as capture/registry.py names its
# sources: one table, no chain of tests; the hidapi backend is imported only when named.
OPENERS: dict[str, Callable[[ControllerSpec, _Opening], ControllerInput]] = {
    "none": _open_none, "auto": _open_device, "hidraw": _open_device, "replay": _open_replay,
    "midi": _refuse_midi,
}
