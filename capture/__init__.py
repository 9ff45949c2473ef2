"""Camera sources, the clip recorder and the clip library.

A leaf package: it imports nothing else of the project. It speaks numpy arrays and small
value objects (:class:`Frame`, :class:`LoadedClip`).
"""
from capture.frame import Frame
from capture.clip_file import ClipError, LoadedClip, load_clip

__all__ = ["Frame", "ClipError", "LoadedClip", "load_clip"]
