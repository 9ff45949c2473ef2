"""render: draws what the players decide on a real GL context, headless or in a window.

A leaf package: it imports nothing else of ours and takes plain data. Per output frame the
caller passes one :class:`RegionLayer` per region: frames ``a`` and ``b`` as (clip_id, index),
a blend ``weight`` (0 -> a, 1 -> b) and a ``transition`` (cut, crossfade or morph along DIS
optical flow; ``flow_pair`` names the jump whose flow a fade's frames share, so it is computed
once per jump), and an ``opacity`` that scales the region's mask. Regions are float masks at source
resolution set once with :meth:`Renderer.set_regions`. Frames come from
``frame_provider(clip_id, index)`` (BGR uint8) and are cached on the GPU (LRU within
``cache_bytes``).

A minimal end-to-end run, headless, writing a video::

    import numpy as np
    import render

    frames = {("clip", i): np.full((480, 640, 3), i * 8, np.uint8) for i in range(30)}
    with render.create_context(headless=True) as context:
        renderer = render.Renderer(context, source_size=(640, 480), output_size=(1280, 720),
                                   frame_provider=lambda clip, i: frames[clip, i])
        with render.VideoFileOutput("out.avi", fps=30, size=(1280, 720)) as out:
            for i in range(29):
                renderer.draw([render.RegionLayer(0, ("clip", i), ("clip", i + 1), 0.5)])
                out.write(renderer)          # or: image = renderer.read()  (BGR uint8)
        renderer.release()

Regions: ``renderer.set_regions([background_ones, mask1, ...], feather_px=0)``; layers draw in
list order, each over the ones before through its mask. Frames can be pushed instead of
provided: ``renderer.frames.upload((clip_id, index), bgr)``.

Live, in a window: ``context = render.create_context(headless=False, fullscreen=True,
monitor=0)`` and ``out = render.WindowOutput(context, fps=30)``; ``out.write(renderer)`` waits
for the frame's slot, presents it and counts ``out.dropped``; stop when ``out.should_close``.
A process uses either a headless context or windows at a time: release the headless one first
(mixing EGL and GLX contexts on one thread is refused with a clear error).
"""
from importlib import import_module

# Each name and its module, imported on first use (PEP 562): ``from render.errors import
# RenderError`` must not load moderngl and OpenCV, so that ``installation --help`` answers at
# once. A submodule's name (``render.context``) imports that submodule.
_HOMES = {
    "context": ("GLContext", "GPUMemoryError", "HeadlessContext", "check_gl", "create_context"),
    "errors": ("RenderError", "RenderInputError"),
    "morph_flow": ("FlowCache", "dense_flow"),
    "frame_cache": ("FrameCache",),
    "geometry": ("Placement", "place"),
    "outputs": ("Output", "OutputError", "PngOutput", "VideoFileOutput", "WindowOutput"),
    "pacing": ("FramePacer",),
    "renderer": ("TRANSITIONS", "RegionLayer", "Renderer"),
}
_WHERE = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    else:
        try:
            value = import_module(f"{__name__}.{name}")
        except ModuleNotFoundError:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


__all__ = [
    "RenderError", "RenderInputError", "GLContext", "GPUMemoryError", "HeadlessContext", "check_gl",
    "create_context",
    "FlowCache", "dense_flow", "FrameCache", "Placement", "place", "Output", "OutputError",
    "PngOutput", "VideoFileOutput", "WindowOutput", "FramePacer", "TRANSITIONS", "RegionLayer",
    "Renderer",
]
