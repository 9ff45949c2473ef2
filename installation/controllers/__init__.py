"""Game-controller input for the installation: any standard HID game controller, decoded from
its own report descriptor, with hot-plug, recording and replay, and a mapping to steering.

Layers, lowest first (each module's docstring says why it is built the way it is):

* :mod:`.descriptor`, :mod:`.parser` - report descriptor model and decoder, and the parser
  (:func:`parse_descriptor`)
  (our own: hid-tools is GPL and appears only in tests).
* :mod:`.state` - raw values to a :class:`ControlState` (axes in [-1, 1], hat, buttons).
* :mod:`.hidapi` - hidapi discovery (``hidraw`` backend preferred, ``hid`` fallback).
* :mod:`.recording` - JSON Lines recordings and a report player that replaces the hidapi device.
* :mod:`.device_spec` - the controller spec (``auto | none | hidraw:PATH | replay:FILE``),
  parsed in this one place for the options, the config, the device checks and opening.
* :mod:`.input` - :class:`ControllerInput` (hot-plug, deadlines).
* :mod:`.opening` - :func:`open_controller`: the spec's kind picks its opener from one table.
* :mod:`.mapping` - :class:`ControlMapping` (config) and :class:`SteeringMapper` ->
  :class:`Steering`.

Typical use (the render loop)::

    ctl = open_controller(args.controller, clock=lambda: frame / fps)   # or spec 'auto'
    mapper = SteeringMapper(ControlMapping.from_dict(config.get("controller")), mode=args.control)
    steering = mapper.update(ctl.poll())     # once per output frame
"""
from installation.controllers.descriptor import DescriptorError, Field, Report, ReportDescriptor
from installation.controllers.device_spec import (
                                                 ControllerSpec,
                                                 ControllerSpecError,
                                                 parse_controller_spec,
)
from installation.controllers.hidapi import DeviceInfo, HidapiSource, find_controllers, load_backend
from installation.controllers.input import ControllerEvent, ControllerInput
from installation.controllers.mapping import ControlMapping, Steering, SteeringMapper
from installation.controllers.opening import NullSource, open_controller
from installation.controllers.parser import parse_descriptor
from installation.controllers.recording import (
                                                 ControllerReplaySource,
                                                 ManualClock,
                                                 RealTimeClock,
                                                 Recording,
                                                 RecordingError,
                                                 RecordingWriter,
                                                 ReportPlayer,
)
from installation.controllers.state import ControlState, Normaliser

__all__ = [
    "ControlMapping", "ControlState", "ControllerEvent", "ControllerInput",
    "ControllerReplaySource", "ControllerSpec", "ControllerSpecError", "DescriptorError",
    "DeviceInfo", "Field", "HidapiSource", "ManualClock", "Normaliser", "NullSource",
    "RealTimeClock", "Recording", "RecordingError", "RecordingWriter", "Report",
    "ReportDescriptor", "ReportPlayer", "Steering", "SteeringMapper", "find_controllers",
    "load_backend", "open_controller", "parse_controller_spec", "parse_descriptor",
]
