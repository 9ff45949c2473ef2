"""The gallery's 3D video portrait: a clip recorded with depth is shown as a surface lifted by
its depth, which the visitor's stick looks around (``[display] portrait = true``).

The flat renderer still draws every frame (regions, crossfades, morphs and clip fades all stay
its job); when every clip in the frame has depth, the portrait takes the flat renderer's
picture at the source's size as its colour and draws it on the frame's depth from the orbit's
view, and the output shows the portrait instead. The depth is that of the same picture: one
layer's frame (or the two frames it crossfades, blended by the same weight), or with several
layers (regions, a fade between two clips with depth) the layers' through their masks cut hard
(a clip fade's layer counts where mask times opacity is over a half, so the surface changes
clip half way through it). A flow region's live picture has no depth of its own: it lies on
the depth under it.

A frame showing any clip without depth (a fade from a portrait clip to a flat one included:
it cuts to flat at the fade's start) is the flat picture, exactly as with the portrait off;
the portrait renderer is then released, and made again when a clip with depth comes back.
A clip's depth is found through its frame store: a library clip's folder (a clip still being
recorded plays flat until the show moves onto its library file).

Every portrait frame is drawn matted, the subject cut by its colour matte over the background
plate, from what the portrait matte part (:mod:`installation.runtime.parts.portrait_mattes`)
prepared: one layer's frame (or the two it crossfades), or with several layers the layers'
matted frames composited through their masks (:meth:`render.portrait_grid.MeshMaker.composite`).
A visitor never sees the torn depth mesh: a frame whose matted frames are not all ready yet is
the flat picture (the front view, what the portrait would show head-on), and the portrait comes
back only once the part has the frames after it ready too (``LEAD`` of them), so a part
catching up does not flicker between the two; the view then eases out from the front to the
stick's. The drawing only looks for a matted frame, it never waits for one.

The view eases after the stick every drawn frame (:class:`installation.depth.orbit.Orbit`);
while a portrait waits for its matted frames it is held at the front, where the flat picture
is, so the portrait that follows turns out of it instead of jumping to the stick's view.
"""
from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

import render
from installation.depth.orbit import Orbit
from installation.runtime.fade import ClipFade
from installation.runtime.frames import FrameStore
from installation.runtime.parts.portrait_depth import ClipDepth, clip_depth
from installation.runtime.parts.portrait_mattes import LEAD
from installation.runtime.show import Show
from render.portrait_mesh import MeshDepth, PortraitRenderer

if TYPE_CHECKING:
    from installation.runtime.parts.portrait_mattes import PortraitMattes

log = logging.getLogger(__name__)


class PortraitDisplay:
    """Chooses, per drawn frame, the flat picture or the portrait of it; see the module.

    ``renderer`` is the gallery's flat renderer, ``stores`` its frame stores by clip id (the
    gallery's own dict: a clip leaving it leaves the cache too). ``enabled`` False: always the
    flat renderer (the orbit still follows the stick). ``mattes``: the part preparing the
    matted frames (needed when enabled). ``matted`` says whether the last picture was the
    portrait; ``drawn`` and ``waited`` count the portrait frames and the frames of portrait
    clips shown flat while their matted frames were not ready."""

    def __init__(self, context, renderer: render.Renderer, stores: Mapping[str, FrameStore],
                 fps: float, *, enabled: bool = True, fit: str = "letterbox",
                 mattes: PortraitMattes | None = None):
        if enabled and mattes is None:
            raise ValueError("a portrait display draws matted frames: give it its matte part")
        self.context, self.renderer, self.stores = context, renderer, stores
        self.mattes, self.matted = mattes, False
        self.enabled, self.fit = enabled, fit
        self.size = renderer.source_size
        self.orbit = Orbit(fps)
        self.view = self.orbit.view
        self.portrait: PortraitRenderer | None = None
        self.made = self.drawn = self.waited = 0  # portrait renderers made (and released)
        self._stick: tuple[float, float] | None = None
        self._clips: dict[str, ClipDepth | None] = {}
        self._waiting = True  # the portrait comes on only with frames ahead ready
        self._masks: tuple[Show | None, ClipFade | None, list[np.ndarray]] = (None, None, [])

    def steer(self, stick: tuple[float, float] | None) -> None:
        """The visitor's stick this tick (x right, y down) or None when it rests."""
        self._stick = stick

    def picture(self, layers: list[render.RegionLayer], show: Show | None,
                fade: ClipFade | None):
        """What the output shows for the frame the flat renderer just drew from ``layers``
        (``show`` and ``fade`` as the gallery has them): the renderer itself, or the portrait
        drawn from it. Either has ``read()`` and ``present(screen)``."""
        self.view = self.orbit.step(self._stick)
        self.matted = False
        if not self.enabled:
            return self.renderer
        self._forget_gone_clips()
        # a layer drawn from no clip's store (a flow region's live picture) has no depth of
        # its own: it lies on the depth of what is under it
        layers = [layer for layer in layers if layer.a[0] in self.stores]
        keys = [key for layer in layers for key in layer.plan()[1:] if key is not None]
        clips = {cid: self._clip(cid) for cid, _ in keys}
        portrait = show is not None and bool(keys) and None not in clips.values()
        self.mattes.show(clips if portrait else ())
        if not portrait:
            self._waiting = True
            self._release_portrait()
            return self.renderer
        meshes = {key: self.mattes.ready(key) for key in keys}  # the part hears of each miss
        parts = self._parts(layers, show, fade)
        if not self._ready({key: meshes[key] for _, a, b, _ in parts for key in (a, b)
                            if key is not None}):
            self.waited += 1
            self.orbit.view = self.view = (0.0, 0.0)  # the flat picture is the front view
            return self.renderer
        if self.portrait is None:
            self.portrait = PortraitRenderer(self.context, self.size, self.renderer.canvas_size,
                                             fit=self.fit, viewport=self.renderer.viewport)
            self.made += 1
            log.info("portrait on for %s", show.clip_id)
        self._set_pivot(show, fade, clips, keys)
        colour = self.renderer.source_texture  # the flat picture at the source size
        if len(parts) == 1:
            _, a, b, weight = parts[0]
            self.portrait.draw(colour, meshes[a], colour if b else None,
                               meshes[b] if b else None, weight if b else 0.0, self.view)
        else:
            self.portrait.draw(colour, self.portrait.maker.composite(
                [(cover, meshes[a], meshes[b] if b else None, weight)
                 for cover, a, b, weight in parts]), view=self.view)
        self.matted = True
        self.drawn += 1
        return self.portrait

    def _parts(self, layers: list[render.RegionLayer], show: Show, fade: ClipFade | None):
        """(cover, frame a, frame b or None, b's weight) of the layers the portrait's surface
        is made of, in drawing order: a layer counts where its mask times its opacity is over
        a half, so one that covers nothing yet (a clip fading in, before half way) or lies
        under one that covers everything (the clip faded out, past half way) is left out, and
        its frames need no matte yet."""
        if len(layers) == 1:
            _, a, b = layers[0].plan()
            return [(None, a, b, layers[0].weight)]
        masks = self._region_masks(show, fade)
        parts = []
        for layer in reversed(layers):
            mask = masks[layer.region]
            cover = mask if layer.opacity >= 1.0 else mask * layer.opacity
            hard = cover > 0.5
            if hard.any() or layer is layers[0]:
                parts.append((cover, *layer.plan()[1:], layer.weight))
            if layer is layers[0] or hard.all():
                break
        return parts[::-1]

    def release(self) -> None:
        """Release the portrait's GL objects and drop every cache (at shutdown)."""
        self._release_portrait()
        self._clips.clear()

    def __enter__(self) -> "PortraitDisplay":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def _ready(self, meshes: dict[tuple[str, int], MeshDepth | None]) -> bool:
        """Whether this frame is drawn as the portrait: the matted frames it is made of are
        ready and, after a wait, the LEAD frames from each on too (the part drafts onward
        from the play: one faster than the show gets that far ahead)."""
        if any(mesh is None for mesh in meshes.values()):
            self._waiting = True
            return False
        if self._waiting and not all(self.mattes.ahead(key, LEAD) for key in meshes):
            return False
        self._waiting = False
        return True

    # --- depth per clip ----------------------------------------------------------------------
    def _clip(self, clip_id: str) -> ClipDepth | None:
        if clip_id not in self._clips:
            store = self.stores.get(clip_id)
            self._clips[clip_id] = clip_depth(store) if store is not None else None
        return self._clips[clip_id]

    def _look(self, clip: ClipDepth, index: int) -> None:
        """The clip's pivot, once: the middle of the nearest body's box in a frame's depth."""
        from capture.depth_frames import read_depth
        from installation.depth.box import subject_range
        clip.looked = True
        box = subject_range(read_depth(clip.folder, index))
        if box is not None:
            clip.pivot_mm = (box[0] + box[1]) / 2

    def _set_pivot(self, show: Show, fade: ClipFade | None,
                   clips: dict[str, ClipDepth | None], keys) -> None:
        """The camera orbits the shown clip's subject; through a clip fade the pivot moves
        from the old clip's subject to the new one's, so the view does not jump."""
        for cid, index in keys:
            if not clips[cid].looked:
                self._look(clips[cid], index)
        new = clips.get(show.clip_id) or self._clip(show.clip_id)
        pivot = new.pivot_mm if new is not None else None
        old = clips.get(fade.old.clip_id) if fade is not None else None
        if fade is not None and old is not None and None not in (old.pivot_mm, pivot):
            w = fade.done / (fade.frames + 1)
            pivot = (1.0 - w) * old.pivot_mm + w * pivot
        if pivot is not None:
            self.portrait.pivot_mm = pivot

    def _region_masks(self, show: Show, fade: ClipFade | None) -> list[np.ndarray]:
        """The renderer's region masks for this frame (as the gallery set them), made once
        per show and fade."""
        cached_show, cached_fade, masks = self._masks
        if cached_show is not show or cached_fade is not fade:
            masks = (fade.masks(show, self.size) if fade is not None
                     else ClipFade.masks_of(show, self.size))
            self._masks = (show, fade, masks)
        return masks

    def _forget_gone_clips(self) -> None:
        for cid in [cid for cid in self._clips if cid not in self.stores]:
            del self._clips[cid]

    def _release_portrait(self) -> None:
        if self.portrait is not None:
            self.portrait.release()
            self.portrait = None
            log.info("portrait off")
        self._masks = (None, None, [])

