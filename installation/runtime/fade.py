"""A crossfade from one show to the next, drawn region by region (the gallery's clip change)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

import render
from installation.runtime.show import Show


class ClipFade:
    """A crossfade between two shows, each drawn with all its layers (see Gallery._layers).

    During the fade the renderer's regions are the old show's masks followed by the new
    show's (:meth:`masks`; a show without regions has one all-ones mask), so both keep playing
    region by region: the old show's layers are drawn as they are, then the new show's, their
    regions offset by ``offset`` and at opacity w rising from 1/(frames+1) to
    frames/(frames+1); the next frame shows the new show alone. Where the new show is one
    full-picture layer this is the plain crossfade (1 - w) old + w new; inside a region of the
    new show its background and region mix in over the old picture, one after the other.
    """

    def __init__(self, old: Show, frames: int, size: tuple[int, int]):
        self.old = old
        self.frames = max(1, frames)
        self.done = 0
        self.offset = self.mask_count(old)  # the new show's region 0 in the renderer

    @staticmethod
    def mask_count(show: Show) -> int:
        """How many renderer regions a show uses (what :meth:`masks_of` would return)."""
        return len(show.masks) if show.masks else 1

    @staticmethod
    def masks_of(show: Show, size: tuple[int, int]) -> list[np.ndarray]:
        """A show's renderer masks (background first), or one all-ones mask without regions."""
        return list(show.masks) if show.masks else [np.ones(size[::-1], np.float32)]

    def masks(self, new: Show, size: tuple[int, int]) -> list[np.ndarray]:
        """The renderer's regions while the fade runs: old show's masks, then the new one's."""
        return self.masks_of(self.old, size) + self.masks_of(new, size)

    def layers(self, new: Show) -> list[render.RegionLayer]:
        """One output frame of the fade: both shows advance one frame."""
        self.done += 1
        w = self.done / (self.frames + 1)
        return self.old.layers() + [
            replace(layer, region=layer.region + self.offset, opacity=w)
            for layer in new.layers()]
