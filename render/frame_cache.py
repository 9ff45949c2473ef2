"""Frames on the GPU: a texture array of RGBA8 layers with least-recently-used eviction.

Each frame is uploaded once and then drawn from its layer for as long as it stays in the cache,
so a video texture that keeps revisiting the same frames costs no upload at all. Frames arrive
as BGR uint8 (OpenCV's order) and are stored as RGBA8, the layout GPUs keep textures in: an
RGB8 upload makes the driver repack every texel (on llvmpipe about 13x slower; here
benchmarks/render.py measures a plain RGB8 write at about 1.8x our cvtColor plus RGBA8 write).
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Callable, Hashable, Iterable

import cv2
import moderngl
import numpy as np

from .context import check_gl
from .errors import RenderInputError
from .gl_owner import GLOwner

FrameKey = tuple[str, int]
FrameProvider = Callable[[str, int], np.ndarray]


class FrameCache:
    """Maps (clip_id, frame index) to a layer of one ``TextureArray``.

    ``capacity`` (layers) is ``cache_bytes // (w * h * 4)``, at most the GL limit on array
    layers. :meth:`layers` returns the layers for the frames of one draw, uploading the ones
    missing and evicting the least recently used; frames of the same call never evict each
    other. Raises :class:`~render.context.GPUMemoryError` if the array cannot be allocated, and
    :class:`~render.errors.RenderInputError` for frames larger than the GL's textures.
    """

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], cache_bytes: int):
        self.size = (int(size[0]), int(size[1]))
        w, h = self.size
        side = ctx.info["GL_MAX_TEXTURE_SIZE"]
        if max(w, h) > side:  # refused here, before GL answers GL_INVALID_VALUE
            raise RenderInputError(f"a {w}x{h} picture is larger than this GPU draws ({side} "
                                   "pixels a side at most); scale the clip down first")
        limit = ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"]
        self.capacity = min(int(cache_bytes) // (w * h * 4), limit)
        if self.capacity < 1:
            raise ValueError(f"cache_bytes={cache_bytes} holds no {w}x{h} RGBA8 frame")
        self.texture = ctx.texture_array((w, h, self.capacity), 4)
        check_gl(ctx, f"a frame cache of {self.capacity} layers of {w}x{h} RGBA8")
        self.texture.repeat_x = self.texture.repeat_y = False
        self._layers: OrderedDict[Hashable, int] = OrderedDict()
        self._rgba = np.empty((h, w, 4), np.uint8)
        self.uploads = 0

    def __len__(self) -> int:
        return len(self._layers)

    def __contains__(self, key: FrameKey) -> bool:
        return key in self._layers

    def layers(self, keys: Iterable[FrameKey], provider: FrameProvider) -> list[int]:
        """The layer of each key, calling ``provider(clip_id, index)`` for frames not cached."""
        keys = list(keys)
        if len(set(keys)) > self.capacity:
            raise ValueError(f"one draw needs {len(set(keys))} frames; the cache holds "
                             f"{self.capacity}: raise cache_bytes")
        for key in keys:  # touch hits first, so the misses below evict none of this draw's
            if key in self._layers:
                self._layers.move_to_end(key)
        return [self._layers[key] if key in self._layers else self.upload(key, provider(*key))
                for key in keys]

    def upload(self, key: FrameKey, image: np.ndarray) -> int:
        """Store a BGR uint8 HxWx3 frame under ``key`` (replacing any frame there); its layer."""
        w, h = self.size
        if image.shape != (h, w, 3) or image.dtype != np.uint8:
            raise ValueError(f"frame {key} is {image.dtype} {image.shape}; expected uint8 "
                             f"({h}, {w}, 3) BGR")
        if key in self._layers:
            layer = self._layers.pop(key)
        elif len(self._layers) < self.capacity:
            layer = len(self._layers)
        else:
            _, layer = self._layers.popitem(last=False)
        cv2.cvtColor(image, cv2.COLOR_BGR2RGBA, dst=self._rgba)
        self.texture.write(self._rgba, viewport=(0, 0, layer, w, h, 1))
        self._layers[key] = layer
        self.uploads += 1
        return layer

    def release(self) -> None:
        self.texture.release()
        self._layers.clear()


class PublishedPicture(GLOwner):
    """A GL owner that draws its picture into one RGBA8 texture of ``self.size``
    (``self.output``), which the gallery either reads back or hands to the renderer as a
    region's frame without it leaving the GPU: the one way every such drawer does both."""

    def _own_output(self, output: moderngl.Texture) -> None:
        """Take ``output`` (a texture already owned) as the picture, with the framebuffer that
        draws into it and the buffers its pixels are copied through (once, in the set-up)."""
        w, h = self.size
        self.output = output
        self._fbo = self._own(self.ctx.framebuffer(color_attachments=[output]))
        self._pbo = self._own(self.ctx.buffer(reserve=w * h * 4))
        self._readback = np.empty((h, w, 4), np.uint8)

    def read(self) -> np.ndarray:
        """The last drawn picture, BGR uint8 (h, w, 3), top row first."""
        self._fbo.read_into(self._readback, components=4)
        return cv2.cvtColor(self._readback, cv2.COLOR_RGBA2BGR)

    def publish(self, frames: FrameCache, key: FrameKey) -> int:
        """Copy the last drawn picture into ``frames`` (the renderer's frame cache, this size)
        under ``key`` on the GPU (no readback once the key has a layer), for the renderer to
        draw as a region's frame; its layer."""
        if frames.size != self.size:
            raise ValueError(f"the frame cache holds {frames.size} frames; the picture is "
                             f"{self.size}")
        layer = frames.layers([key], lambda *_: self.read())[0]
        self._fbo.read_into(self._pbo, components=4)
        frames.texture.write(self._pbo, viewport=(0, 0, layer, *self.size, 1))
        return layer
