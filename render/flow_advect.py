"""Flow-map synthesis on the GPU: a picture that streams along a dense field, forever.

:data:`PHASES` phases with staggered restarts each show a source picture read through a map
of source positions; every frame each map is carried one step along the field
(``flow_advect``), and the phases are blended with the caller's weights in a way that keeps the
detail (``flow_blend``). The caller decides when a phase restarts and with which source (it
restarts at weight 0, so it is never seen jumping), and passes the controller's rotation and speed
per frame: the field is bent live without being uploaded again. Everything here is plain data in,
pixels out (a leaf of the project); :meth:`FlowAdvect.publish` puts the result in a
:class:`~render.frame_cache.FrameCache` layer on the GPU, so the region renderer composes a flow
region like any other frame.
"""
from __future__ import annotations

import math

import cv2
import moderngl
import numpy as np

from .context import check_gl
from .frame_cache import PublishedPicture
from .programs import build_program, set_uniforms

MEAN_SHRINK = 8  # the local mean the blend keeps detail around: 8 x 8 pixel boxes
PHASES = 4       # phases blended: two maps of two phases each (RGBA32F), four sources


def control_matrix(speed: float = 1.0, rotation_deg: float = 0.0) -> tuple[float, ...]:
    """The 2x2 matrix (column-major, GLSL's order) that turns and scales field vectors.

    Rotation is clockwise on screen for positive degrees (y points down the picture)."""
    c, s = math.cos(math.radians(rotation_deg)), math.sin(math.radians(rotation_deg))
    return (speed * c, speed * s, -speed * s, speed * c)


class FlowAdvect(PublishedPicture):
    """The :data:`PHASES`-phase flow-map renderer for one picture of ``size`` (w, h).

    ``field`` (rows, cols, 2) float32 source pixels a frame, on any grid over the picture;
    ``mask`` (h, w) float in [0, 1], 1 where it flows; ``background`` (h, w, 3) BGR uint8, what
    shows where it does not; ``margin`` pixels of padding on every side of each source picture
    (:meth:`set_source` takes pictures of (h + 2 margin, w + 2 margin)). ``shaders`` names the
    two fragment programs with their defines (the benchmark swaps in its texture-reads floor).

    Both passes draw only the mask's bounding box (:attr:`box`): a waterfall in a corner costs
    its corner, and the rest of the output keeps the background written once.
    """

    SHADERS = (("flow_advect.frag.glsl", {}), ("flow_blend.frag.glsl", {}))

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], field: np.ndarray,
                 mask: np.ndarray, background: np.ndarray, margin: int,
                 shaders: tuple[tuple[str, dict], tuple[str, dict]] = SHADERS):
        PublishedPicture.__init__(self)
        self.ctx = ctx
        self.size = w, h = int(size[0]), int(size[1])
        self.margin = int(margin)
        if mask.shape != (h, w) or background.shape != (h, w, 3):
            raise ValueError(f"mask {mask.shape} and background {background.shape} must be the "
                             f"picture's {w}x{h}")
        try:
            self._field = self._texture(field.shape[1::-1], 2, np.ascontiguousarray(
                field, np.float32), "f4")
            self._mask = self._texture((w, h), 1, np.rint(np.clip(mask, 0, 1) * 255).astype(
                np.uint8), "f1")
            self._background = self._texture((w, h), 4, cv2.cvtColor(background,
                                                                      cv2.COLOR_BGR2RGBA), "f1")
            flowing = np.asarray(mask) > 0.5
            level = background[flowing].mean(axis=0) if flowing.any() else np.zeros(3)
            self._level = tuple(float(v) / 255.0 for v in level[::-1])  # BGR to RGB
            padded = (w + 2 * self.margin, h + 2 * self.margin)
            self._sources = [self._texture(padded, 4, None, "f1") for _ in range(PHASES)]
            self._mean_size = tuple(-(-side // MEAN_SHRINK) for side in padded)
            self._means = [self._texture(self._mean_size, 4, None, "f4")
                           for _ in range(PHASES)]
            # two generations (ping-pong) of the two map textures (two phases each)
            self._maps = [[self._texture((w, h), 4, None, "f4") for _ in range(2)]
                          for _ in range(2)]
            self._map_fbos = [self._own(ctx.framebuffer(color_attachments=pair))
                              for pair in self._maps]
            self._own_output(self._texture((w, h), 4, None, "f1"))
            units = dict(u_maps0=0, u_maps1=1, u_field=2, u_source=(3, 4, 5, 6),
                         u_mean=(7, 8, 9, 10), u_mask=11, u_background=12,
                         u_size=(float(w), float(h)))
            self._advect = self._program(*shaders[0], units)
            self._blend = self._program(*shaders[1], units)
            self.output.write(cv2.cvtColor(background, cv2.COLOR_BGR2RGBA))
            x, y, bw, bh = cv2.boundingRect((np.asarray(mask) > 0).astype(np.uint8))
            self.box = (x, y, bw, bh) if bw and bh else (0, 0, w, h)
            for fbo in (*self._map_fbos, self._fbo):
                fbo.scissor = self.box
            x, y, bw, bh = self.box
            set_uniforms(self._advect[0], u_box=(x + 0.5, y + 0.5, x + bw - 0.5, y + bh - 0.5))
            self._current = 0
            self.restart((True,) * PHASES)
        except BaseException:
            self.release()
            raise

    def _texture(self, size, components: int, data, dtype: str) -> moderngl.Texture:
        texture = self._own(self.ctx.texture(size, components, data, dtype=dtype))
        check_gl(self.ctx, f"a {size[0]}x{size[1]} flow texture")
        texture.repeat_x = texture.repeat_y = False
        return texture

    def _program(self, fragment: str, defines: dict, units: dict):
        program = self._own(build_program(self.ctx, "fullscreen.vert.glsl", fragment, defines,
                                          **units))
        return program, self._own(self.ctx.vertex_array(program, []))

    def set_source(self, phase: int, picture: np.ndarray) -> None:
        """The source picture of ``phase`` (0 .. PHASES - 1), padded by :attr:`margin`: BGRA
        uint8, the alpha the luma's sharpening delta around 128 (see ``flow_blend``)."""
        w, h = self.size
        expected = (h + 2 * self.margin, w + 2 * self.margin, 4)
        if picture.shape != expected or picture.dtype != np.uint8:
            raise ValueError(f"a flow source is {picture.dtype} {picture.shape}; expected uint8 "
                             f"{expected}")
        rgba = cv2.cvtColor(picture, cv2.COLOR_BGRA2RGBA)
        self._sources[phase].write(rgba)
        # box means, read linearly: a mip level's trilinear mean for a fraction of its cost
        # (no mipmaps to build at each restart, one bilinear read of a small texture); float,
        # so the read is not rounded to 8 bits (flow_blend)
        means = cv2.resize(rgba, self._mean_size, interpolation=cv2.INTER_AREA)
        self._means[phase].write(means.astype(np.float32) / 255.0)

    def restart(self, phases: tuple[bool, ...]) -> None:
        """Give the chosen phases the identity map now (each pixel reads its own place)."""
        w, h = self.size
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float32) + 0.5
        identity = np.stack([xs, ys, xs, ys], -1)
        for k, texture in enumerate(self._maps[self._current]):
            current = np.frombuffer(texture.read(), np.float32).reshape(h, w, 4)
            keep = np.repeat(~np.array(phases[2 * k:2 * k + 2], bool), 2)
            texture.write(np.where(keep, current, identity).astype(np.float32))

    def draw(self, weights: tuple[float, ...],
             gains: tuple[float, ...] = (1.0,) * PHASES, spread: float = 1.0) -> None:
        """Blend the phases into :attr:`output` with their current maps (``weights``: one a
        phase, summing to 1; ``gains``: each phase's detail gain at its age, times the frame's
        mix scale; ``spread``: the scale of the local means' mix around the flowing area's mean
        colour; both from ``installation.flow.mixing``)."""
        program, vao = self._blend
        set_uniforms(program, u_margin=float(self.margin), u_weight=tuple(map(float, weights)),
                     u_gain=tuple(map(float, gains)), u_level=self._level,
                     u_spread=float(spread))
        self._bind()
        self._fbo.use()
        self._fbo.viewport = (0, 0, *self.size)
        self.ctx.disable(moderngl.BLEND)
        vao.render(moderngl.TRIANGLES, vertices=3)

    def advect(self, speed: float = 1.0, rotation_deg: float = 0.0,
               restart: tuple[bool, ...] = (False,) * PHASES) -> None:
        """Carry every phase's map one frame along the field turned by ``rotation_deg`` and
        scaled by ``speed``; a phase in ``restart`` gets the identity map instead."""
        program, vao = self._advect
        set_uniforms(program, u_control=control_matrix(speed, rotation_deg),
                     u_restart=tuple(float(r) for r in restart))
        self._bind()
        target = 1 - self._current
        self._map_fbos[target].use()
        self._map_fbos[target].viewport = (0, 0, *self.size)
        self.ctx.disable(moderngl.BLEND)
        vao.render(moderngl.TRIANGLES, vertices=3)
        self._current = target

    def _bind(self) -> None:
        for unit, texture in enumerate((*self._maps[self._current], self._field,
                                        *self._sources, *self._means, self._mask,
                                        self._background)):
            texture.use(unit)
