"""The gallery's 3D video portrait: a clip recorded with depth is shown as a surface lifted by
its depth, which the visitor's stick looks around (``[display] portrait = true``).

The flat renderer still draws every frame (regions, crossfades, morphs and clip fades all stay
its job); when every clip in the frame has depth, the portrait takes the flat renderer's
picture at the source's size as its colour and draws it on the frame's depth from the orbit's
view, and the output shows the portrait instead. The depth is that of the same picture: one
layer's frame (or the two frames it crossfades, blended by the same weight), or with several
layers (regions, a fade between two clips with depth) the layers' depths through their masks
cut hard (:func:`installation.depth.composite.composite_depth`; a clip fade's layer counts
where mask times opacity is over a half, so the surface changes clip half way through it). A
flow region's live picture has no depth of its own: it lies on the depth under it.

A frame showing any clip without depth (a fade from a portrait clip to a flat one included:
it cuts to flat at the fade's start) is the flat picture, exactly as with the portrait off;
the portrait renderer is then released, and made again when a clip with depth comes back.
A clip's depth is found through its frame store: a library clip's folder (a clip still being
recorded plays flat until the show moves onto its library file). Depth frames are read and
turned into meshes on demand, kept in a bounded cache, and a clip's entries go with its store.

A frame shown alone (one layer, or the two frames it crossfades) is drawn matted, the subject
cut by its colour matte over the background plate, once the portrait matte part
(:mod:`installation.runtime.parts.portrait_mattes`) has prepared it; until then, and for several
layers composited, it is the torn depth mesh. The drawing only looks for a matted frame, it
never waits for one.

The view eases after the stick every drawn frame (:class:`installation.depth.orbit.Orbit`),
flat or not, so a portrait that comes on screen continues the view the visitor is holding.
"""
from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Mapping
from typing import TYPE_CHECKING

import cv2
import numpy as np

import render
from installation.depth.composite import composite_depth
from installation.depth.orbit import Orbit
from installation.runtime.fade import ClipFade
from installation.runtime.frames import FrameStore
from installation.runtime.parts.portrait_depth import ClipDepth, clip_depth
from installation.runtime.show import Show
from render.portrait_mesh import MeshDepth, PortraitRenderer

if TYPE_CHECKING:
    from installation.runtime.parts.portrait_mattes import PortraitMattes

log = logging.getLogger(__name__)
MESH_BYTES = 256 << 20  # the mesh cache: ~65 frames of 720p, ~230 of 360p


class PortraitDisplay:
    """Chooses, per drawn frame, the flat picture or the portrait of it; see the module.

    ``renderer`` is the gallery's flat renderer, ``stores`` its frame stores by clip id (the
    gallery's own dict: a clip leaving it leaves the cache too). ``enabled`` False: always the
    flat renderer (the orbit still follows the stick). ``mattes``: the part preparing matted
    frames (None: always the torn mesh); ``matted`` says whether the last portrait was."""

    def __init__(self, context, renderer: render.Renderer, stores: Mapping[str, FrameStore],
                 fps: float, *, enabled: bool = True, fit: str = "letterbox",
                 mattes: PortraitMattes | None = None):
        self.context, self.renderer, self.stores = context, renderer, stores
        self.mattes, self.matted = mattes, False
        self.enabled, self.fit = enabled, fit
        self.size = renderer.source_size
        self.orbit = Orbit(fps)
        self.view = self.orbit.view
        self.portrait: PortraitRenderer | None = None
        self.made = 0  # portrait renderers made (and released) over the run
        self._stick: tuple[float, float] | None = None
        self._clips: dict[str, ClipDepth | None] = {}
        self._meshes: OrderedDict[tuple[str, int], MeshDepth] = OrderedDict()
        self._mesh_bytes = 0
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
        if not self.enabled:
            return self.renderer
        self._forget_gone_clips()
        # a layer drawn from no clip's store (a flow region's live picture) has no depth of
        # its own: it lies on the depth of what is under it
        layers = [layer for layer in layers if layer.a[0] in self.stores]
        keys = [key for layer in layers for key in layer.plan()[1:] if key is not None]
        clips = {cid: self._clip(cid) for cid, _ in keys}
        if self.mattes is not None:
            self.mattes.show(clips if show is not None and None not in clips.values() else ())
        if show is None or not keys or None in clips.values():
            self._release_portrait()
            return self.renderer
        if self.portrait is None:
            self.portrait = PortraitRenderer(self.context, self.size, self.renderer.output_size,
                                             fit=self.fit)
            self.made += 1
            log.info("portrait on for %s", show.clip_id)
        colour = self.renderer.source_texture  # the flat picture at the source size
        if len(layers) == 1:
            _, a, b = layers[0].plan()
            mesh_a, mesh_b = self._matted(a, b)
            self.matted = mesh_a is not None
            if not self.matted:
                mesh_a = self._mesh(a)
                mesh_b = self._mesh(b) if b is not None else None
            self._set_pivot(show, fade, clips)
            self.portrait.draw(colour, mesh_a, colour if b else None, mesh_b,
                               layers[0].weight if b else 0.0, self.view)
        else:
            masks = self._region_masks(show, fade)
            parts = []
            for layer in layers:
                _, a, b = layer.plan()
                mask = masks[layer.region]
                parts.append((mask if layer.opacity >= 1.0 else mask * layer.opacity, a, b,
                              layer.weight))
            depth = composite_depth(parts, self._depth)
            self.matted = False  # a composited picture has no matte of its own
            self._set_pivot(show, fade, clips)
            self.portrait.draw(colour, depth, view=self.view)
        return self.portrait

    def release(self) -> None:
        """Release the portrait's GL objects and drop every cache (at shutdown)."""
        self._release_portrait()
        self._clips.clear()

    def __enter__(self) -> "PortraitDisplay":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    # --- depth per clip and frame ------------------------------------------------------------
    def _clip(self, clip_id: str) -> ClipDepth | None:
        if clip_id not in self._clips:
            store = self.stores.get(clip_id)
            self._clips[clip_id] = clip_depth(store) if store is not None else None
        return self._clips[clip_id]

    def _depth(self, key: tuple[str, int]) -> np.ndarray:
        """A source frame's depth (uint16 mm) at the gallery's picture size."""
        from capture.depth_frames import read_depth
        from installation.depth.box import subject_range
        clip = self._clips[key[0]]
        depth = read_depth(clip.folder, key[1])
        if (depth.shape[1], depth.shape[0]) != self.size:  # a depth is never blended
            depth = cv2.resize(depth, self.size, interpolation=cv2.INTER_NEAREST)
        if not clip.looked:
            clip.looked = True
            box = subject_range(depth)
            if box is not None:
                clip.pivot_mm = (box[0] + box[1]) / 2
        return depth

    def _matted(self, a: tuple[str, int], b: tuple[str, int] | None):
        """Frames a and b (None: a alone) matted, if the part has them both ready; else
        (None, None). A clip's pivot is still looked for in its first depth read here."""
        if self.mattes is None:
            return None, None
        mesh_a = self.mattes.ready(a)
        mesh_b = self.mattes.ready(b) if b is not None else None
        if mesh_a is None or (b is not None and mesh_b is None):
            return None, None
        if not self._clips[a[0]].looked:
            self._depth(a)
        return mesh_a, mesh_b

    def _mesh(self, key: tuple[str, int]) -> MeshDepth:
        """A source frame's mesh depth, prepared with its own clip's pivot, cached."""
        mesh = self._meshes.get(key)
        if mesh is not None:
            self._meshes.move_to_end(key)
            return mesh
        clip = self._clips[key[0]]
        depth = self._depth(key)
        self.portrait.pivot_mm = clip.pivot_mm
        mesh = self.portrait.prepare(depth)
        clip.pivot_mm = self.portrait.pivot_mm  # None: the renderer took it from this frame
        self._meshes[key] = mesh
        self._mesh_bytes += mesh.nbytes
        while self._mesh_bytes > MESH_BYTES and len(self._meshes) > 1:
            self._mesh_bytes -= self._meshes.popitem(last=False)[1].nbytes
        return mesh

    def _set_pivot(self, show: Show, fade: ClipFade | None,
                   clips: dict[str, ClipDepth | None]) -> None:
        """The camera orbits the shown clip's subject; through a clip fade the pivot moves
        from the old clip's subject to the new one's, so the view does not jump."""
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
        gone = [cid for cid in self._clips if cid not in self.stores]
        for cid in gone:
            del self._clips[cid]
        if gone:
            for key in [k for k in self._meshes if k[0] in gone]:
                self._mesh_bytes -= self._meshes.pop(key).nbytes

    def _release_portrait(self) -> None:
        if self.portrait is not None:
            self.portrait.release()
            self.portrait = None
            log.info("portrait off")
        self._meshes.clear()
        self._mesh_bytes = 0
        self._masks = (None, None, [])

