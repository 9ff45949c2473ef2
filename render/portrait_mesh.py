"""The 3D video portrait: a frame drawn as a surface lifted by its own depth, seen from an
orbiting camera.

Takes plain data: BGR frames (or textures holding them top row first) and their depth
(uint16 millimetres, 0 = unmeasured, aligned to the colour frame). A vertex every ``step``
pixels is lifted to its depth through the camera's intrinsics (a pinhole of horizontal field of
view ``hfov``, the OAK colour camera's by default), so that the front view puts every vertex
back on its own pixel, and the camera orbits a pivot at the subject's depth: ``view`` = (yaw,
pitch) degrees, yaw > 0 moving the camera to the right around the subject, pitch > 0 moving it
up. Near things then move against far ones: real parallax.

Where the depth jumps between neighbouring vertices by more than ``tear`` of the nearer one,
the mesh is torn instead of stretched into a rubber sheet from a head to the wall: the
geometry shader pulls such a cell's far corners to its near depth, and the fragment shader
keeps only the cell's pixels whose own depth is near or unmeasured, in their own colours (the
body's edge to the pixel, whatever the mesh step). What is seen through the tear is the back
layer, drawn first: a grid half as fine with everything nearer than the subject's back
(``pivot * (1 + BODY_DEPTH)``) replaced by the farther surface around it, in depth and in
colour, so the wall behind a visitor continues where the visitor hid it. Unmeasured vertices
(stereo's holes) take the depth of their farthest measured neighbours: a hole at a body's edge is
background the second camera could not see, and show the colour of the wall they were filled from. A
crossfade between frames blends their depths as it blends their colours.

That torn mesh, cut at the depth's own jumps, is what a frame without a matte gets; from the side
its outline is sawtoothed, stereo's outliers fly off it as specks and past the picture's edges
there is nothing. Given the frame's colour matte (:meth:`PortraitRenderer.prepare` with
``matte`` and ``colour``), the portrait is two other layers (:mod:`render.portrait_layers`): the
subject alone, its outliers culled against the matte, laid over by the matte's soft alpha (the
outline is the colour matte's, anti-aliased), before the background plate, inpainted where the
subject hid it and reaching past the picture's edges. Preparing a frame (:meth:`prepare`)
is the renderer's :class:`render.portrait_grid.MeshMaker`, which needs no GL and so can run in
another thread.

:meth:`PortraitRenderer.draw` renders the mesh at the source's size (its picture holds no finer
detail; at 1080p llvmpipe's fragment work would triple the frame time) with a depth buffer, then
scales it into ``output_size`` letterboxed, like the flat renderer's two passes; :meth:`read`
gives BGR uint8 top row first and :meth:`present` shows it on a window's screen, as
:class:`~render.renderer.Renderer` does.
"""
from __future__ import annotations

import cv2
import moderngl
import numpy as np

from .blit import Blit
from .context import GLContext, check_gl
from .geometry import Placement, inside, place, seen_from
from .gl_owner import GLOwner
from .portrait_grid import MeshDepth, MeshMaker, default_step
from .programs import set_uniforms, shader_source

HFOV_DEGREES = 69.0  # the OAK colour camera's horizontal field of view
TEAR = 0.08  # neighbours further apart in depth than this share of the nearer one: torn
CLIP_MM = (50.0, 100_000.0)  # near and far planes


def orbit_matrix(yaw_degrees: float, pitch_degrees: float) -> np.ndarray:
    """The rotation that takes camera coordinates (x right, y down, z forward), relative to the
    pivot, to those of the camera moved ``yaw`` to the right and ``pitch`` up around it."""
    y, p = np.radians(yaw_degrees), np.radians(pitch_degrees)
    turn = np.array([[np.cos(y), 0.0, np.sin(y)], [0.0, 1.0, 0.0],
                     [-np.sin(y), 0.0, np.cos(y)]])
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(p), -np.sin(p)],
                     [0.0, np.sin(p), np.cos(p)]])
    return tilt @ turn


class PortraitRenderer(GLOwner):
    """Draws frames as a torn depth mesh from an orbiting camera; see the module docstring.

    ``source_size`` (w, h) is the frames' size; ``output_size`` defaults to the context's.
    Over several projectors, as the flat :class:`~render.renderer.Renderer`: ``output_size``
    is the whole canvas the picture is fitted into and ``viewport`` (x, y, w, h from its top
    left) the part this renderer draws; its output is w x h.
    ``step``: pixels between mesh vertices (None: :func:`default_step`).
    ``pivot_mm`` is the depth the camera orbits (the subject's); None takes the 20th
    percentile of the first frame's measured depth (a subject in front of a wall), kept after.
    """

    def __init__(self, context: GLContext | moderngl.Context, source_size: tuple[int, int],
                 output_size: tuple[int, int] | None = None, step: int | None = None,
                 hfov: float = HFOV_DEGREES, tear: float = TEAR, pivot_mm: float | None = None,
                 fit: str = "letterbox", viewport: tuple[int, int, int, int] | None = None):
        self.ctx: moderngl.Context = getattr(context, "ctx", context)
        self.source_size = (int(source_size[0]), int(source_size[1]))
        if output_size is None and not hasattr(context, "size"):
            raise ValueError("output_size is needed with a bare moderngl context")
        self.canvas_size = tuple(int(v) for v in (output_size or context.size))
        self.viewport = inside(viewport, self.canvas_size)
        self.output_size = self.viewport[2:]
        step = default_step(self.source_size) if step is None else int(step)
        if not 1 <= step <= min(self.source_size):
            raise ValueError(f"step {step}: a vertex every 1 to {min(self.source_size)} pixels")
        if not 0.0 < hfov < 180.0 or tear <= 0.0:
            raise ValueError(f"hfov {hfov} must lie in (0, 180) degrees and tear {tear} be > 0")
        self.tear = float(tear)
        # the frames' preparation (no GL): prepare, set_behind and the pivot are the maker's
        self.maker = MeshMaker(self.source_size, step, pivot_mm)
        self.prepare, self.set_behind = self.maker.prepare, self.maker.set_behind
        w, h = self.source_size
        fx = w / 2 / np.tan(np.radians(hfov) / 2)
        self.focal = (fx, fx)  # square pixels
        self.placement = seen_from(place(self.source_size, self.canvas_size, fit), self.viewport)
        self.step = step
        self._grids = self.maker.grids
        self._rgba = np.empty((h, w, 4), np.uint8)
        self._readback = np.empty((self.output_size[1], self.output_size[0], 3), np.uint8)
        GLOwner.__init__(self)
        try:
            self._build()
        except BaseException:
            self.release()
            raise

    def _build(self) -> None:
        ctx, (w, h) = self.ctx, self.source_size
        self._colour = [self._own(ctx.texture((w, h), 4)) for _ in range(2)]
        self._depths = [self._own(ctx.texture((w, h), 1, dtype="f4")) for _ in range(2)]
        for texture in self._colour + self._depths:
            texture.repeat_x = texture.repeat_y = False
        for texture in self._depths:  # a pixel's own depth, never a blend across an edge
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._mattes = [self._own(ctx.texture((w, h), 1)) for _ in range(2)]
        self._plates = [self._own(ctx.texture((w, h), 4)) for _ in range(2)]
        for texture in self._mattes + self._plates:
            texture.repeat_x = texture.repeat_y = False
        check_gl(ctx, f"two {w}x{h} portrait colour, depth, matte and plate textures")

        def program(blend: int, plate: int) -> moderngl.Program:
            def source(name: str) -> str:
                version, rest = shader_source(name).split("\n", 1)
                return f"{version}\n#define BLEND {blend}\n#define PLATE {plate}\n{rest}"
            made = ctx.program(vertex_shader=source("portrait.vert.glsl"),
                               geometry_shader=source("portrait.geom.glsl"),
                               fragment_shader=source("portrait.frag.glsl"))
            set_uniforms(made, u_colour_a=0, u_colour_b=1, u_depth_a=2, u_depth_b=3,
                         u_matte_a=4, u_matte_b=5, u_plate_a=6, u_plate_b=7,
                         u_size=self.source_size, u_focal=self.focal, u_clip=CLIP_MM)
            return made

        self._programs = {(blend, plate): self._own(program(blend, plate))
                          for blend in (0, 1) for plate in (0, 1)}
        layouts = (("1f 2f 1f 8x", "in_z_a", "in_uv_a", "in_z_b"),  # b's colour unread
                   ("1f 2f 1f 2f", "in_z_a", "in_uv_a", "in_z_b", "in_uv_b"))
        self._layers, self._vaos = [], {}
        for layer, grid in enumerate(self._grids):  # back, front, plate
            pixels = self._own(ctx.buffer(grid.pixels.tobytes()))
            indices = self._own(ctx.buffer(grid.indices.tobytes()))
            buffer = self._own(ctx.buffer(reserve=len(grid.pixels) * 6 * 4, dynamic=True))
            self._layers.append(buffer)
            for blend in (0, 1):
                self._vaos[layer, blend] = self._own(ctx.vertex_array(
                    self._programs[blend, int(layer == 2)], [(pixels, "2f", "in_pixel"),
                                            (buffer, *layouts[blend])], index_buffer=indices))
        self._picture = self._own(ctx.texture((w, h), 4))
        self._picture.repeat_x = self._picture.repeat_y = False
        self._depth = self._own(ctx.depth_renderbuffer((w, h)))
        check_gl(ctx, f"a {w}x{h} portrait target")
        self._fbo = self._own(ctx.framebuffer(color_attachments=[self._picture],
                                              depth_attachment=self._depth))
        whole = Placement((0, 0, w, h), (0.0, 0.0, 1.0, 1.0))
        if self.output_size == self.source_size and self.placement == whole:  # no scaling pass
            self.output_texture, self._output_fbo = self._picture, self._fbo
        else:
            self.output_texture = self._own(ctx.texture(self.output_size, 4))
            check_gl(ctx, f"a {self.output_size[0]}x{self.output_size[1]} portrait output")
            self._output_fbo = self._own(ctx.framebuffer(
                color_attachments=[self.output_texture]))
        self._blit = self._own(Blit(ctx))

    @property
    def pivot_mm(self) -> float | None:
        """The depth the camera orbits (mm); None until a frame is prepared, if not given."""
        return self.maker.pivot_mm

    @pivot_mm.setter
    def pivot_mm(self, value: float | None) -> None:
        self.maker.pivot_mm = value

    def draw(self, colour_a: np.ndarray | moderngl.Texture, depth_a: np.ndarray | MeshDepth,
             colour_b: np.ndarray | moderngl.Texture | None = None,
             depth_b: np.ndarray | MeshDepth | None = None, weight: float = 0.0,
             view: tuple[float, float] = (0.0, 0.0)) -> None:
        """Render frame a, or a crossfaded towards b by ``weight`` (0 -> a, 1 -> b; colours and
        depths both), from ``view`` = (yaw, pitch) degrees. Colours: BGR uint8 at the source
        size, or textures holding the picture top row first (a renderer's output texture).
        Depths: uint16 mm arrays, or what :meth:`prepare` made of them."""
        if not 0.0 <= weight <= 1.0:
            raise ValueError(f"weight must lie in [0, 1], not {weight}")
        blend = int(colour_b is not None and weight > 0.0)
        mesh_a = depth_a if isinstance(depth_a, MeshDepth) else self.prepare(depth_a)
        mesh_b = mesh_a
        if blend:
            if depth_b is None:
                raise ValueError("a crossfade needs frame b's depth too")
            mesh_b = depth_b if isinstance(depth_b, MeshDepth) else self.prepare(depth_b)
        matted = mesh_a.alpha is not None
        if (mesh_b.alpha is not None) != matted:
            raise ValueError("a crossfade needs both frames prepared with a matte, or neither")
        for slot, (colour, mesh) in enumerate(((colour_a, mesh_a),
                                               (colour_b, mesh_b) if blend else (None, None))):
            if colour is not None:
                self._texture(slot, colour).use(slot)
                self._depths[slot].write(mesh.image)
                self._depths[slot].use(2 + slot)
                if matted:
                    self._mattes[slot].write(mesh.alpha)
                    self._mattes[slot].use(4 + slot)
                    self._plates[slot].write(mesh.plate)
                    self._plates[slot].use(6 + slot)
        turn = orbit_matrix(*view).T.astype("f4").tobytes()
        self._fbo.use()
        self._fbo.viewport = (0, 0, *self.source_size)
        self._fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        self.ctx.disable(moderngl.BLEND)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<="  # where the layers coincide (the wall) the front one wins
        # with a matte the plate stands behind and the subject is laid over it by its alpha
        self.ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA,
                               moderngl.ZERO, moderngl.ONE)
        for layer, (a, b) in (((2 if matted else 0), (mesh_a.back, mesh_b.back)),
                              (1, (mesh_a.front, mesh_b.front))):
            self._layers[layer].write(np.concatenate([a, b], axis=1).tobytes())
            program = self._programs[blend, int(layer == 2)]
            program["u_turn"].write(turn)
            # the back layer is never torn: it is what shows through the front layer's tears;
            # nor is a matted subject: its outline is the matte's, and a tear inside it would
            # show the wall through the body and cut slivers off its edge
            torn = layer == 1 and not matted
            set_uniforms(program, u_pivot=float(self.pivot_mm or 1000.0),
                         u_weight=float(weight), u_tear=self.tear if torn else 1e30,
                         u_matted=int(matted), u_seam=tuple(3.0 * self._grids[layer].step / v
                                                            for v in self.source_size))
            self.ctx.polygon_offset = (0.0, 0.0) if layer == 1 else (1.0, 4.0)
            if layer == 1 and matted:
                self.ctx.enable(moderngl.BLEND)
            self._vaos[layer, blend].render(moderngl.TRIANGLES)
        self.ctx.disable(moderngl.BLEND)
        self.ctx.polygon_offset = (0.0, 0.0)
        self.ctx.depth_func = "<"
        self.ctx.disable(moderngl.DEPTH_TEST)
        if self._output_fbo is not self._fbo:
            self._blit.draw(self._picture, self._output_fbo, self.placement)

    def _texture(self, slot: int, colour: np.ndarray | moderngl.Texture) -> moderngl.Texture:
        if isinstance(colour, moderngl.Texture):
            return colour
        w, h = self.source_size
        if colour.shape != (h, w, 3) or colour.dtype != np.uint8:
            raise ValueError(f"colour frame is {colour.dtype} {colour.shape}; the portrait "
                             f"takes BGR uint8 ({h}, {w}, 3)")
        cv2.cvtColor(colour, cv2.COLOR_BGR2RGBA, dst=self._rgba)
        self._colour[slot].write(self._rgba)
        return self._colour[slot]

    def read(self) -> np.ndarray:
        """The last drawn picture as BGR uint8 (h, w, 3), top row first."""
        self._output_fbo.read_into(self._readback, components=3)
        return cv2.cvtColor(self._readback, cv2.COLOR_RGB2BGR)

    def present(self, framebuffer: moderngl.Framebuffer, flip: bool = True) -> None:
        """Draw the last picture into ``framebuffer`` (a window's screen), letterboxed; ``flip``
        because a window's first row is the bottom of the screen."""
        self._blit.draw(self.output_texture, framebuffer,
                        place(self.output_size, framebuffer.size, "letterbox"), flip=flip)
