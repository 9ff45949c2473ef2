"""Source specs (``scheme:argument``) and backends registered lazily by name.

A backend is imported only when a spec names it, so a machine without depthai can still replay
files. As in imageio, "no backend of that name" (:class:`UnknownBackend`) and "that backend's
package is not installed" (:class:`BackendNotInstalled`) are different errors.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

from capture.errors import BackendNotInstalled, UnknownBackend
from capture.source import Source


@dataclass(frozen=True)
class Backend:
    target: str  # "module:Class", the class having ``from_spec(argument, **options)``
    requires: tuple[str, ...]  # import names whose absence means "not installed"
    install: str  # what to tell the user to install
    usage: str  # example spec for messages


_BACKENDS: dict[str, Backend] = {}


def register_backend(scheme: str, target: str, *, requires: tuple[str, ...] = (),
                     install: str = "", usage: str = "") -> None:
    _BACKENDS[scheme] = Backend(target, requires, install, usage or f"{scheme}:...")


register_backend("v4l2", "capture.v4l2:V4L2Source", requires=("cv2",),
                 install="opencv-contrib-python-headless",
                 usage="v4l2:/dev/video0, v4l2:0, v4l2:NAME")
register_backend("depthai", "capture.oak:DepthaiSource", requires=("depthai",),
                 install="depthai>=3", usage="depthai, depthai:DEVICE_ID")
register_backend("depthai-replay", "capture.oak_replay:DepthaiReplaySource", requires=("depthai",),
                 install="depthai>=3", usage="depthai-replay:PATH")
register_backend("replay", "capture.replay:ClipReplaySource", requires=("cv2",),
                 install="opencv-contrib-python-headless", usage="replay:PATH")


def parse_spec(spec: str) -> tuple[str, str]:
    """``"v4l2:/dev/video0"`` -> ``("v4l2", "/dev/video0")``;
    ``"depthai"`` -> ``("depthai", "")``."""
    scheme, _, argument = spec.partition(":")
    if scheme not in _BACKENDS:
        known = "; ".join(b.usage for b in _BACKENDS.values())
        raise UnknownBackend(f"unknown source {spec!r}: a source is one of {known}")
    if not argument and scheme in ("replay", "depthai-replay"):
        raise UnknownBackend(f"source {spec!r} needs a path: {_BACKENDS[scheme].usage}")
    return scheme, argument


def source_class(scheme: str) -> type[Source]:
    backend = _BACKENDS[scheme]
    module_name, _, class_name = backend.target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] in backend.requires:
            raise BackendNotInstalled(f"source backend {scheme!r} needs the Python package "
                                      f"{exc.name!r}: pip install {backend.install}") from exc
        raise
    return getattr(module, class_name)


def source_problem(spec: str) -> str | None:
    """What this machine lacks for ``spec`` (its backend's package, a device node, a file),
    found without opening it; None when nothing is missing."""
    scheme, argument = parse_spec(spec)
    try:
        cls = source_class(scheme)
    except BackendNotInstalled as exc:
        return str(exc)
    return cls.problem(argument)


def make_source(spec: str, **options) -> Source:
    """The source a spec names, not yet opened."""
    scheme, argument = parse_spec(spec)
    cls = source_class(scheme)
    try:
        return cls.from_spec(argument, **options)
    except TypeError as exc:
        raise UnknownBackend(f"source {spec!r}: {exc}") from exc


def open_source(spec: str, **options) -> Source:
    """Open the source a spec names; use the result directly or in a ``with`` block."""
    return make_source(spec, **options).open()
