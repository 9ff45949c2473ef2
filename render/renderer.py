"""The two-pass renderer: regions composited at source resolution, then fitted to the output.

Pass 1 draws each region's frame (a, a and b crossfaded, or a and b morphed along optical flow)
into a source-sized framebuffer, through the region's mask, over the regions drawn before it,
tile by tile (:mod:`render.mask_tiles`: empty tiles skipped, blending only on feathered edges).
Pass 2 scales that picture to the output size with letterbox or crop; when the output is the
source size it is skipped and pass 1 draws straight into the output. The output stays in an
offscreen framebuffer whose first row is the image's top row: :meth:`Renderer.read` needs no
flip, and a window shows it through :meth:`Renderer.present`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import moderngl
import numpy as np

from .blit import Blit
from .context import GLContext, check_gl
from .frame_cache import FrameCache, FrameKey, FrameProvider
from .geometry import inside, place, seen_from
from .gl_owner import GLOwner
from .mask_tiles import prepare_masks
from .morph_flow import FlowCache
from .programs import build_program, set_uniforms

TRANSITIONS = ("cut", "crossfade", "morph")
_CUT, _CROSSFADE, _MORPH = 0, 1, 2  # the MODE each pass-1 program is compiled with


@dataclass(frozen=True, slots=True)
class RegionLayer:
    """What one region shows in one output frame.

    ``a`` and ``b`` are (clip_id, frame index). ``weight`` runs from 0 (all ``a``) to 1 (all
    ``b``). ``transition`` says how a and b meet: ``cut`` shows whichever of them the weight is
    nearer, ``crossfade`` blends them, ``morph`` blends them while warping both along the
    optical flow a -> b. With ``b`` None the region shows ``a``.

    ``flow_pair`` (morph only) names the two frames whose flow the morph warps along; None means
    (a, b) itself. A jump's fade moves both a and b on by one frame each output frame (the old
    sequence continues while the new one fades in), so the correspondence between them stays
    that of the jump's first pair (exactly so for steady motion): callers pass that first pair
    for every frame of the fade, and the flow is computed once per jump, not once per frame.
    The current a and b are warped along it.

    ``opacity`` scales the region's mask: the layer is laid over what is below it with
    ``mask * opacity`` (a clip change fades a whole second set of layers in with it).
    """

    region: int
    a: FrameKey
    b: FrameKey | None = None
    weight: float = 0.0
    transition: str = "crossfade"
    flow_pair: tuple[FrameKey, FrameKey] | None = None
    opacity: float = 1.0

    def __post_init__(self):
        if self.transition not in TRANSITIONS:
            raise ValueError(f"transition must be one of {TRANSITIONS}, not {self.transition!r}")
        if not 0.0 <= self.weight <= 1.0:
            raise ValueError(f"weight must lie in [0, 1], not {self.weight}")
        if not 0.0 <= self.opacity <= 1.0:
            raise ValueError(f"opacity must lie in [0, 1], not {self.opacity}")

    def plan(self) -> tuple[int, FrameKey, FrameKey | None]:
        """(shader mode, first frame, second frame or None) with the trivial cases folded."""
        if self.b is None or self.weight == 0.0:
            return _CUT, self.a, None
        if self.weight == 1.0 or self.transition == "cut":
            return _CUT, (self.b if self.weight >= 0.5 else self.a), None
        return (_MORPH if self.transition == "morph" else _CROSSFADE), self.a, self.b


def _no_provider(clip_id: str, index: int) -> np.ndarray:
    raise KeyError(f"frame ({clip_id!r}, {index}) is not in the frame cache and the renderer "
                   "has no frame_provider")


class Renderer(GLOwner):
    """Draws lists of :class:`RegionLayer` on a GL context and reads the result back.

    ``frame_provider(clip_id, index)`` returns a BGR uint8 frame of ``source_size`` (w, h); it
    is called on a frame-cache miss and for the two frames of each new morph pair. Frames can
    also be pushed with ``renderer.frames.upload(key, image)``. ``output_size`` defaults to the
    context's size. Until :meth:`set_regions` is called there is one region covering everything.
    ``shader`` names the pass-1 fragment shader in render/shaders (the benchmark swaps in its
    floor); ``flow_*`` tune the morph's DIS flow (see :class:`~render.morph_flow.FlowCache`).

    One picture over several projectors: ``output_size`` is then the whole canvas the source is
    fitted into, and ``viewport`` (x, y, w, h, from the canvas's top left) the part of it this
    renderer draws, read and presents: its output is w x h. Soft edges for projectors that
    overlap are a pass over the finished picture (:class:`~render.blend.BlendedPicture`), which
    may be more than this renderer's (the 3D portrait, the sprites).
    """

    def __init__(self, context: GLContext | moderngl.Context, source_size: tuple[int, int],
                 output_size: tuple[int, int] | None = None, fit: str = "letterbox",
                 frame_provider: FrameProvider | None = None, cache_bytes: int = 512 << 20,
                 flow_downscale: int = 2, flow_preset: str = "medium", flow_capacity: int = 8,
                 shader: str = "composite.frag.glsl",
                 viewport: tuple[int, int, int, int] | None = None):
        self.ctx: moderngl.Context = getattr(context, "ctx", context)
        self.source_size = (int(source_size[0]), int(source_size[1]))
        if output_size is None and not hasattr(context, "size"):
            raise ValueError("output_size is needed with a bare moderngl context")
        self.canvas_size = tuple(int(v) for v in (output_size or context.size))
        self.viewport = inside(viewport, self.canvas_size)
        self.output_size = self.viewport[2:]
        self.placement = seen_from(place(self.source_size, self.canvas_size, fit), self.viewport)
        self._readback = np.empty((self.output_size[1], self.output_size[0], 4), np.uint8)
        self.provider = frame_provider or _no_provider
        GLOwner.__init__(self)
        self._tile_objects: list = []
        try:
            self.frames = self._own(FrameCache(self.ctx, self.source_size, cache_bytes))
            self.flows = self._own(FlowCache(self.ctx, flow_capacity, flow_downscale, flow_preset))
            self._blit = self._own(Blit(self.ctx))
            self._programs = {  # (mode, opaque) -> program
                (mode, opaque): self._own(build_program(
                    self.ctx, "tiles.vert.glsl", shader, {"MODE": mode, "OPAQUE": int(opaque)},
                    u_frames=0, u_masks=1, u_flow=2, u_size=self.source_size))
                for mode in (_CUT, _CROSSFADE, _MORPH) for opaque in (False, True)}
            self.output_texture, self._output_fbo = self._target(self.output_size)
            # same size: no pass 2
            if (self.placement.viewport == (0, 0, *self.source_size)
                    and self.output_size == self.source_size):
                self._source, self._source_fbo = self.output_texture, self._output_fbo
            else:
                self._source, self._source_fbo = self._target(self.source_size)
            self.set_regions([np.ones(self.source_size[::-1], np.float32)])
        except BaseException:
            self.release()
            raise

    def _target(self, size: tuple[int, int]) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        texture = self._own(self.ctx.texture(size, 4))
        check_gl(self.ctx, f"a {size[0]}x{size[1]} render target")
        texture.repeat_x = texture.repeat_y = False
        return texture, self._own(self.ctx.framebuffer(color_attachments=[texture]))

    @property
    def regions(self) -> int:
        """How many regions :meth:`set_regions` defined."""
        return len(self._tiles.opaque)

    @property
    def mask_levels(self) -> np.ndarray:
        """The region masks as drawn, uint8 (regions, h, w), feathered: what another renderer
        given them (divided by 255, no feather) draws the same picture with (lockstep)."""
        return self._tiles.masks

    def set_regions(self, masks: Sequence[np.ndarray], feather_px: float = 0.0) -> None:
        """Set the region masks: float HxW arrays in [0, 1] at source resolution, one a region.

        Regions are drawn in the order of the layers passed to :meth:`draw`, each over what is
        already there (``out = mix(out, region, mask)``, starting from black); make region 0 all
        ones to have a background. Masks are used as given unless ``feather_px`` > 0, in which
        case each is blurred with a Gaussian of sigma ``feather_px / 2`` (soft edge about
        ``feather_px`` wide either side) - pass hard 0/1 masks then. Masks are stored as 8 bits.
        """
        w, h = self.source_size
        tiles = prepare_masks(masks, self.source_size, feather_px)
        self._release_tiles()
        self._masks = self.ctx.texture_array((w, h, len(tiles.masks)), 1, tiles.masks.tobytes())
        self._tile_objects.append(self._masks)
        check_gl(self.ctx, f"{len(tiles.masks)} {w}x{h} region masks")
        buffer = self.ctx.buffer(tiles.vertices.tobytes())
        self._tile_objects.append(buffer)
        self._vaos = {variant: self.ctx.vertex_array(program, [(buffer, "2f", "in_pixel")])
                      for variant, program in self._programs.items()}
        self._tile_objects.extend(self._vaos.values())
        self._tiles = tiles

    def draw(self, layers: Sequence[RegionLayer]) -> None:
        """Render one output frame; pixels that no layer's region covers stay black.

        A morph layer's flow is looked up by its ``flow_pair`` (or (a, b)) in :attr:`flows`
        and computed from the provider's frames on a miss; layers of opacity 0 are skipped."""
        for layer in layers:
            if not 0 <= layer.region < self.regions:
                raise ValueError(f"region {layer.region} does not exist ({self.regions} regions)")
        layers = [layer for layer in layers if layer.opacity > 0.0]
        plans = [layer.plan() for layer in layers]
        keys = [key for _, a, b in plans for key in (a, b) if key is not None]
        slots = iter(self.frames.layers(keys, self.provider))

        fbo = self._source_fbo
        fbo.use()
        fbo.viewport = (0, 0, *self.source_size)
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA  # premultiplied
        self.frames.texture.use(0)
        self._masks.use(1)
        covered = False  # whether an earlier layer drew anything (a region's tiles are disjoint)
        for layer, (mode, a, b) in zip(layers, plans):
            layer_a = next(slots)
            layer_b = next(slots) if b is not None else layer_a
            if mode == _MORPH:
                fa, fb = layer.flow_pair or (a, b)
                self.flows.texture((fa, fb), lambda fa=fa, fb=fb: (self.provider(*fa),
                                                                   self.provider(*fb))).use(2)
            solid = layer.opacity >= 1.0
            for (first, count), opaque in ((self._tiles.opaque[layer.region], True),
                                           (self._tiles.partial[layer.region], False)):
                if not count:
                    continue
                set_uniforms(self._programs[mode, opaque], u_mask=layer.region,
                             u_layer_a=layer_a, u_layer_b=layer_b, u_weight=float(layer.weight),
                             u_opacity=float(layer.opacity))
                blend = covered and not (opaque and solid)
                (self.ctx.enable if blend else self.ctx.disable)(moderngl.BLEND)
                self._vaos[mode, opaque].render(moderngl.TRIANGLES, vertices=count, first=first)
            covered = True
        self.ctx.disable(moderngl.BLEND)
        if self._source is not self.output_texture:
            self._blit.draw(self._source, self._output_fbo, self.placement)

    def read(self) -> np.ndarray:
        """The last drawn output as BGR uint8 (H, W, 3), top row first."""
        self._output_fbo.read_into(self._readback, components=4)  # no new buffer per frame
        return cv2.cvtColor(self._readback, cv2.COLOR_RGBA2BGR)

    @property
    def source_texture(self) -> moderngl.Texture:
        """The last composite at the source's size, top row first (before it is scaled into the
        output): what a pass that reworks the picture (the 3D portrait) starts from."""
        return self._source

    def present(self, framebuffer: moderngl.Framebuffer, flip: bool = True) -> None:
        """Draw the last output into ``framebuffer`` (a window's screen), letterboxed to its
        size; ``flip`` because a window's first row is the bottom of the screen."""
        self._blit.present(self.output_texture, framebuffer, flip=flip)

    def _release_tiles(self) -> None:
        for resource in reversed(self._tile_objects):
            resource.release()
        self._tile_objects.clear()

    def _release_more(self) -> None:
        self._release_tiles()
