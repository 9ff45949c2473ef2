"""Optical flow for morph transitions: OpenCV DIS on the CPU, once per frame pair, kept on the GPU.

A morph blends frames a and b while warping each toward the other along the dense flow a -> b.
The flow costs milliseconds to compute, so each (a, b) pair's flow is computed once, stored as
an RG32F texture in uv units (so its resolution need not match the frames') and kept in a
small LRU of textures, released on eviction. Every frame of one jump's fade names the same
pair (:attr:`RegionLayer.flow_pair <render.renderer.RegionLayer>`: where the fade began), so a
jump costs one DIS run however many frames its fade lasts.
"""
from __future__ import annotations

from collections import OrderedDict
from typing import Callable, Hashable

import cv2
import moderngl
import numpy as np

from .context import check_gl

PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


def dense_flow(a: np.ndarray, b: np.ndarray, downscale: int = 2,
               preset: str = "medium") -> np.ndarray:
    """Flow from BGR frame ``a`` to ``b`` in uv units: ``a(p) ~ b(p + flow(p))``.

    Computed on grey images shrunk by the whole factor ``downscale`` (INTER_AREA is fast only at
    whole factors); returns float32 (h // downscale, w // downscale, 2), x then y, as fractions
    of the width and height.
    """
    h, w = a.shape[:2]
    small = (max(1, w // downscale), max(1, h // downscale))
    grey = [cv2.resize(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), small, interpolation=cv2.INTER_AREA)
            for img in (a, b)]
    flow = cv2.DISOpticalFlow_create(PRESETS[preset]).calc(grey[0], grey[1], None)
    flow /= np.array(small, np.float32)
    return flow


class FlowCache:
    """The flow texture of each recently morphed (a, b) pair, computed on first use."""

    def __init__(self, ctx: moderngl.Context, capacity: int = 8, downscale: int = 2,
                 preset: str = "medium"):
        if preset not in PRESETS:
            raise ValueError(f"flow preset must be one of {sorted(PRESETS)}, not {preset!r}")
        self._ctx = ctx
        self.capacity = max(1, int(capacity))
        self.downscale = max(1, int(downscale))
        self.preset = preset
        self._textures: OrderedDict[Hashable, moderngl.Texture] = OrderedDict()
        self.computed = 0

    def texture(self, pair: Hashable,
                frames: Callable[[], tuple[np.ndarray, np.ndarray]]) -> moderngl.Texture:
        """The flow texture of ``pair``; ``frames()`` gives the BGR frames (a, b) on a miss."""
        if pair in self._textures:
            self._textures.move_to_end(pair)
            return self._textures[pair]
        flow = dense_flow(*frames(), downscale=self.downscale, preset=self.preset)
        texture = self._ctx.texture(flow.shape[1::-1], 2, flow.tobytes(), dtype="f4")
        check_gl(self._ctx, f"a {flow.shape[1]}x{flow.shape[0]} flow texture")
        texture.repeat_x = texture.repeat_y = False
        self._textures[pair] = texture
        self.computed += 1
        while len(self._textures) > self.capacity:
            self._textures.popitem(last=False)[1].release()
        return texture

    def release(self) -> None:
        for texture in self._textures.values():
            texture.release()
        self._textures.clear()
