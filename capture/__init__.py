"""Camera sources, the clip recorder and the clip library.

A leaf package: it imports nothing else of the project. It speaks numpy arrays and small
value objects (:class:`Frame`, :class:`LoadedClip`, :class:`ClipInfo`).

Sources are named by spec strings (``v4l2:/dev/video0``, ``v4l2:0``, ``v4l2:NAME``, ``depthai``,
``depthai:ID``, ``depthai-replay:PATH``, ``replay:PATH``) and opened with :func:`open_source`;
backends are imported on first use, so depthai is only loaded when an OAK is named. A clip
recorded with depth keeps it in ``CLIP/depth/`` (:mod:`capture.depth_frames`).
"""
from capture.clip_file import ClipError, LoadedClip, load_clip
from capture.depth_frames import NoDepth, depth_count, has_depth, read_depth, require_depth
from capture.errors import (
                            BackendNotInstalled,
                            CaptureError,
                            DeviceLost,
                            DeviceUnavailable,
                            DiskFull,
                            EndOfStream,
                            SourceNotFound,
                            SourceStalled,
                            UnknownBackend,
)
from capture.frame import Frame
from capture.library import ClipInfo, ClipLibrary, default_store
from capture.recorder import Recorder
from capture.registry import make_source, open_source, parse_spec, register_backend
from capture.source import Source, SourceProperties

__all__ = [
    "Frame", "ClipError", "LoadedClip", "load_clip",
    "Source", "SourceProperties", "open_source", "make_source", "parse_spec", "register_backend",
    "CaptureError", "SourceNotFound", "DeviceUnavailable", "DeviceLost", "SourceStalled", "EndOfStream",
    "UnknownBackend", "BackendNotInstalled", "DiskFull",
    "ClipInfo", "ClipLibrary", "default_store", "Recorder",
    "NoDepth", "depth_count", "has_depth", "read_depth", "require_depth",
]
