"""Camera sources, the clip recorder and the clip library.

A leaf package: it imports nothing else of the project. It speaks numpy arrays and small
value objects (:class:`Frame`, :class:`LoadedClip`, :class:`ClipInfo`).

Sources are named by spec strings (``v4l2:/dev/video0``, ``v4l2:0``, ``v4l2:NAME``, ``depthai``,
``depthai:ID``, ``depthai-replay:PATH``, ``replay:PATH``) and opened with :func:`open_source`;
backends are imported on first use, so depthai is only loaded when an OAK is named. A clip
recorded with depth keeps it in ``CLIP/depth/`` (:mod:`capture.depth_frames`).
"""
from importlib import import_module

# Each name and its module, imported on first use (PEP 562): ``from capture.errors import
# CaptureError`` must not load OpenCV, so that ``installation --help`` answers at once. A
# submodule's name (``capture.partial``) imports that submodule.
_HOMES = {
    "capture.clip_file": ("ClipError", "LoadedClip", "load_clip", "open_clip"),
    "capture.depth_frames": ("NoDepth", "depth_count", "has_depth", "read_depth",
                             "require_depth"),
    "capture.errors": ("BackendNotInstalled", "CaptureError", "DeviceLost", "DeviceUnavailable",
                       "DiskFull", "EndOfStream", "SourceNotFound", "SourceStalled",
                       "UnknownBackend"),
    "capture.frame": ("Frame",),
    "capture.library": ("ClipInfo", "ClipLibrary", "default_store"),
    "capture.recorder": ("Recorder",),
    "capture.registry": ("make_source", "open_source", "parse_spec", "register_backend"),
    "capture.source": ("Source", "SourceProperties"),
}
_WHERE = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(import_module(_WHERE[name]), name)
    else:
        try:
            value = import_module(f"{__name__}.{name}")
        except ModuleNotFoundError:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


__all__ = [
    "Frame", "ClipError", "LoadedClip", "load_clip", "open_clip",
    "Source", "SourceProperties", "open_source", "make_source", "parse_spec", "register_backend",
    "CaptureError", "SourceNotFound", "DeviceUnavailable", "DeviceLost", "SourceStalled",
    "EndOfStream", "UnknownBackend", "BackendNotInstalled", "DiskFull",
    "ClipInfo", "ClipLibrary", "default_store", "Recorder",
    "NoDepth", "depth_count", "has_depth", "read_depth", "require_depth",
]
