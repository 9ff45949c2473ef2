"""Many video sprites at once over a background, premultiplied alpha, crossfaded on jumps.

A sprite clip's crops go to the GPU once, as a *sheet*: a texture array with one crop per
layer (top-left aligned, zeros around it); a flipped frame is the same layer sampled mirrored,
so a mirrored repertoire costs no memory more. Each output frame the caller passes one
:class:`SpriteDraw` per sprite: the sheet, the two crops of its crossfade (layer, flipped,
where the crop's top-left lands on the canvas) and the blend weight. All sprites of one sheet
are one instanced draw; both crops of a crossfade are mixed in one fragment (premultiplied
colours mix linearly), then laid over the canvas with ONE, ONE_MINUS_SRC_ALPHA, in list order.

Plain data in, a leaf like the rest of ``render``: the players live elsewhere.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import cv2
import moderngl
import numpy as np

from .blit import Blit
from .context import GLContext, check_gl
from .errors import RenderInputError
from .geometry import place
from .gl_owner import GLOwner
from .programs import build_program

INSTANCE_FLOATS = 17  # rect 4, a 4 + 2, b 4 + 2, weight 1


@dataclass(frozen=True, slots=True)
class SpriteDraw:
    """One sprite in one output frame. ``a_origin`` is where crop ``a``'s top-left pixel
    corner lands on the canvas (pixels, y down); ``weight`` 0 shows a only, 1 b only."""

    sheet: int
    a: int
    a_origin: tuple[float, float]
    a_flip: bool = False
    b: int | None = None
    b_origin: tuple[float, float] = (0.0, 0.0)
    b_flip: bool = False
    weight: float = 0.0


class SpriteRenderer(GLOwner):
    """Draws sprites over a background picture into an offscreen canvas of ``size`` (w, h),
    read back with :meth:`read` (BGR, top row first) or shown with :meth:`present`."""

    def __init__(self, context: GLContext | moderngl.Context, size: tuple[int, int],
                 background: np.ndarray):
        self.ctx: moderngl.Context = getattr(context, "ctx", context)
        self.size = (int(size[0]), int(size[1]))
        GLOwner.__init__(self)
        self._sheets: list[tuple[moderngl.Texture, tuple[int, int], np.ndarray] | None] = []
        self._readback = np.empty((self.size[1], self.size[0], 4), np.uint8)
        try:
            self._canvas = self._own(self.ctx.texture(self.size, 4))
            check_gl(self.ctx, f"a {self.size[0]}x{self.size[1]} sprite canvas")
            self._fbo = self._own(self.ctx.framebuffer(color_attachments=[self._canvas]))
            self._blit = self._own(Blit(self.ctx))
            self._program = self._own(build_program(self.ctx, "sprite.vert.glsl",
                                                    "sprite.frag.glsl", u_sheet=0,
                                                    u_canvas=self.size))
            self._instances = self._own(self.ctx.buffer(reserve=4 * INSTANCE_FLOATS * 64,
                                                        dynamic=True))
            self._vao = self._own(self.ctx.vertex_array(self._program, [
                (self._instances, "4f 4f 2f 4f 2f 1f/i", "i_rect", "i_a", "i_a_size", "i_b",
                 "i_b_size", "i_weight")]))
            self._plate: moderngl.Texture | None = None  # an uploaded picture, owned
            self._plate_of: np.ndarray | None = None  # the array last uploaded into it
            self._backdrop: moderngl.Texture | None = None  # what draw() puts under sprites
            self.set_background(background)
        except BaseException:
            self.release()
            raise

    def set_background(self, image: np.ndarray) -> None:
        """The picture under the sprites (BGR uint8, any size: stretched to the canvas). The
        same array given again is not uploaded again."""
        if image is not self._plate_of:
            rgb = cv2.cvtColor(cv2.resize(image, self.size, interpolation=cv2.INTER_AREA
                                          if image.shape[1] > self.size[0]
                                          else cv2.INTER_LINEAR), cv2.COLOR_BGR2RGB)
            if self._plate is None:
                self._plate = self._own(self.ctx.texture(self.size, 3))
                check_gl(self.ctx, "the sprite background")
            self._plate.write(np.ascontiguousarray(rgb).tobytes())
            self._plate_of = image
        self._backdrop = self._plate

    def set_background_texture(self, texture: moderngl.Texture) -> None:
        """A picture already on the GPU under the sprites (another renderer's output, top row
        first, stretched to the canvas): no read-back and upload per frame. The texture stays
        its owner's and must live while it is drawn."""
        self._backdrop = texture

    def add_sheet(self, crops: Sequence[np.ndarray]) -> int:
        """Upload one sprite clip's crops (premultiplied BGRA uint8, any sizes); returns the
        sheet's id for :class:`SpriteDraw`."""
        if not crops:
            raise ValueError("a sprite sheet needs at least one crop")
        limit = self.ctx.info.get("GL_MAX_ARRAY_TEXTURE_LAYERS", 2048)
        if len(crops) > limit:
            raise RenderInputError(f"{len(crops)} sprite frames; this GL holds at most {limit} "
                                   f"per sheet (use a shorter clip)")
        sizes = np.array([c.shape[1::-1] for c in crops], np.int64)
        w, h = (int(v) for v in sizes.max(axis=0))
        data = np.zeros((len(crops), h, w, 4), np.uint8)
        for k, c in enumerate(crops):
            data[k, :c.shape[0], :c.shape[1]] = c
        texture = self._own(self.ctx.texture_array((w, h, len(crops)), 4, data.tobytes()))
        check_gl(self.ctx, f"a sheet of {len(crops)} {w}x{h} sprites")
        texture.repeat_x = texture.repeat_y = False
        self._sheets.append((texture, (w, h), sizes))
        return len(self._sheets) - 1

    def remove_sheet(self, sheet: int) -> None:
        """Release a sheet's texture (a sprite that left); its id is not reused."""
        entry = self._sheets[sheet]
        if entry is None:
            return
        self._resources.remove(entry[0])
        entry[0].release()
        self._sheets[sheet] = None

    def draw(self, sprites: Sequence[SpriteDraw]) -> None:
        """One output frame: the background, then every sprite in list order."""
        fbo = self._fbo
        self._blit.draw(self._backdrop, fbo, place(self.size, self.size))
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        k = 0
        while k < len(sprites):  # runs of one sheet keep the list's drawing order
            end = k
            while end < len(sprites) and sprites[end].sheet == sprites[k].sheet:
                end += 1
            self._draw_run(sprites[k:end])
            k = end
        self.ctx.disable(moderngl.BLEND)

    def _draw_run(self, run: Sequence[SpriteDraw]) -> None:
        entry = self._sheets[run[0].sheet]
        if entry is None:
            raise ValueError(f"sprite sheet {run[0].sheet} was removed")
        texture, layer_size, sizes = entry
        rows = np.zeros((len(run), INSTANCE_FLOATS), np.float32)
        for r, s in enumerate(run):
            aw, ah = sizes[s.a]
            b = s.a if s.b is None else s.b
            bw, bh = sizes[b]
            b_origin = s.a_origin if s.b is None else s.b_origin
            x0 = min(s.a_origin[0], b_origin[0])
            y0 = min(s.a_origin[1], b_origin[1])
            x1 = max(s.a_origin[0] + aw, b_origin[0] + bw)
            y1 = max(s.a_origin[1] + ah, b_origin[1] + bh)
            weight = 0.0 if s.b is None else s.weight
            rows[r] = (x0, y0, x1, y1, *s.a_origin, s.a, float(s.a_flip), aw, ah,
                       *b_origin, b, float(s.b_flip if s.b is not None else s.a_flip), bw, bh,
                       weight)
        data = rows.tobytes()
        if len(data) > self._instances.size:
            self._instances.orphan(2 * len(data))
        self._instances.write(data)
        self._fbo.use()
        self._fbo.viewport = (0, 0, *self.size)
        self._program["u_layer_size"] = layer_size
        texture.use(0)
        self._vao.render(moderngl.TRIANGLE_STRIP, vertices=4, instances=len(run))

    def present(self, framebuffer: moderngl.Framebuffer, flip: bool = True) -> None:
        """Draw the last canvas into ``framebuffer`` (a window's screen), letterboxed to its
        size; what :class:`~render.outputs.WindowOutput` calls. ``flip``: a window's first row
        is the bottom of the screen."""
        self._blit.draw(self._canvas, framebuffer, place(self.size, framebuffer.size,
                                                         "letterbox"), flip=flip)

    def read(self) -> np.ndarray:
        """The last drawn canvas as BGR uint8 (H, W, 3), top row first."""
        self._fbo.read_into(self._readback, components=4)
        return cv2.cvtColor(self._readback, cv2.COLOR_RGBA2BGR)
