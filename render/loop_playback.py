"""Playing a loop per pixel on the GPU: one fragment pass a frame, one texture read a pixel.

The caller (``installation/loops``) solves each pixel's period, start and loop count; here they
are an integer texture, the clip's frames one RGBA8 texture array (only the span of frames the
loops read), and ``loop_play.frag.glsl`` works out each pixel's frame: one read of the frame a
pixel shows (two, blended, where its period is stretched to a fractional frame), so an output
frame costs about what a plain blit does whatever the labels, where the numpy playback costs a
pass over the clip's pixels per label. ``dynamism`` is a uniform: the gallery's
trigger moves it every frame with nothing uploaded.
"""
from __future__ import annotations

import cv2
import moderngl
import numpy as np

from .context import check_gl
from .errors import RenderInputError
from .frame_cache import PublishedPicture
from .programs import build_program, set_uniforms

LABEL_MAX = 32767  # the label texture is RGBA16I: llvmpipe fetches RGBA32I texels 4x slower


class LoopPlayback(PublishedPicture):
    """Draws output frame ``t`` of a per-pixel loop at ``dynamism`` into :attr:`output`.

    ``labels`` (h, w, 3 or 4) int: each pixel's (period, start, loops in ``length``), period 1
    a still pixel, and (for ``blend``) its label, the one its coarse cell has. ``onset``
    (h, w) float: the dynamism from which each pixel loops (inf: never); it fades in over
    ``ramp`` of the slider above its onset (onsets are scaled into [0, 1 - ramp], so that
    dynamism 1 plays every loop whole), ramp 0 switches it; still, a looping pixel shows clip
    frame ``still`` (None: its own start). The texture
    holds ``depth`` clip frames from frame ``first`` on, every frame the labels read (start to
    start + period); :meth:`write` puts them in one at a time (the gallery spreads them over its
    ticks), :meth:`load` all at once. ``blend`` = (correction, cells, factor) adds the seams'
    correction: (length, h', w', 3) float in [0, 1] colour units, BGR, per coarse cell and
    output frame, ``cells`` (h', w') the cells' labels, ``factor`` pixels a cell (any
    positive number: a label map scaled to another size keeps its cells' labels).
    """

    def __init__(self, ctx: moderngl.Context, labels: np.ndarray, onset: np.ndarray,
                 length: int, first: int, depth: int, ramp: float = 0.0,
                 blend: tuple[np.ndarray, np.ndarray, float] | None = None,
                 still: int | None = None):
        PublishedPicture.__init__(self)
        self.ctx = ctx
        h, w = labels.shape[:2]
        self.size = (w, h)
        self.length, self.first, self.depth = int(length), int(first), int(depth)
        period, start = labels[..., 0], labels[..., 1]
        reach = np.where(period > 1, start + period, start)
        if (start.min() < first or reach.max() >= first + depth
                or still is not None and not first <= still < first + depth):
            raise RenderInputError(f"the loop reads clip frames {start.min()}..{reach.max()}, "
                                   f"the texture holds {first}..{first + depth - 1}; pass "
                                   "every frame the labels read")
        layers = ctx.info["GL_MAX_ARRAY_TEXTURE_LAYERS"]
        if depth > layers or max(reach.max(), labels[..., 2].max(), self.length) > LABEL_MAX:
            raise RenderInputError(f"a loop reading {depth} frames (up to frame {reach.max()}), "
                                   f"{self.length} long, exceeds what this GPU holds ({layers} "
                                   f"frames, frame and length numbers up to {LABEL_MAX}); "
                                   "loop a shorter span")
        self.ramp = float(ramp)
        self.written = 0  # frames written so far (in order, by the gallery)
        try:
            self._frames = self._own(ctx.texture_array((w, h, depth), 4))
            check_gl(ctx, f"a {depth}-frame {w}x{h} RGBA8 loop texture")
            self._frames.repeat_x = self._frames.repeat_y = False
            table = np.zeros((h, w, 4), np.int16)
            table[..., :labels.shape[-1]] = labels
            self._labels = self._own(ctx.texture((w, h), 4, table, dtype="i2"))
            scaled = np.asarray(onset, np.float32) * np.float32(1 - self.ramp)
            self._onset = self._own(ctx.texture((w, h), 1, np.ascontiguousarray(scaled),
                                                dtype="f4"))
            for texture in (self._labels, self._onset):
                texture.filter = moderngl.NEAREST, moderngl.NEAREST
            self._own_output(self._own(ctx.texture((w, h), 4)))
            self._textures = [self._frames, self._labels, self._onset]
            if blend is not None:
                self._textures += self._blend_textures(*blend)
            self._program = self._own(build_program(
                ctx, "fullscreen.vert.glsl", "loop_play.frag.glsl",
                {"BLEND": int(blend is not None)}, u_frames=0, u_labels=1, u_onset=2,
                u_cells=3, u_correction=4, u_length=self.length, u_first=self.first,
                u_ramp=max(self.ramp, 1e-6), u_factor=float(blend[2] if blend else 1),
                u_still=-1 if still is None else int(still)))
            self._vao = self._own(ctx.vertex_array(self._program, []))
        except BaseException:
            self.release()
            raise
        self._rgba = np.empty((h, w, 4), np.uint8)

    def _blend_textures(self, correction: np.ndarray, cells: np.ndarray,
                        factor: float) -> list:
        t, rows, cols = correction.shape[:3]
        if t != self.length or cells.shape != (rows, cols) or factor <= 0:
            raise RenderInputError(f"a correction of {t} frames of {cols}x{rows} cells for a "
                                   f"loop of {self.length} frames over {cells.shape[1]}x"
                                   f"{cells.shape[0]} cells (factor {factor}); solve it for "
                                   "this loop")
        rgba = np.zeros((t, rows, cols, 4), np.float32)
        rgba[..., :3] = correction[..., ::-1]  # BGR, as the frames were given, to RGB
        right = np.concatenate([cells[:, 1:], cells[:, -1:]], 1)
        below = np.concatenate([cells[1:], cells[-1:]], 0)
        corner = np.concatenate([right[1:], right[-1:]], 0)
        same = (cells == right) & (cells == below) & (cells == corner)
        table = np.ascontiguousarray(np.stack([cells, same], -1), np.int16)
        textures = [self._own(self.ctx.texture((cols, rows), 2, table, dtype="i2")),
                    self._own(self.ctx.texture_array((cols, rows, t), 4, rgba, dtype="f4"))]
        check_gl(self.ctx, f"a {t}-frame {cols}x{rows} loop correction")
        textures[0].filter = moderngl.NEAREST, moderngl.NEAREST
        textures[1].filter = moderngl.LINEAR, moderngl.LINEAR  # within a block of one label
        textures[1].repeat_x = textures[1].repeat_y = False
        return textures

    @property
    def ready(self) -> bool:
        """Whether every frame is in: until then :meth:`draw` would show black."""
        return self.written >= self.depth

    def write(self, k: int, frame: np.ndarray) -> None:
        """Clip frame ``first + k``, BGR uint8 (h, w, 3)."""
        w, h = self.size
        if frame.shape != (h, w, 3) or frame.dtype != np.uint8:
            raise RenderInputError(f"clip frame {self.first + k} is {frame.dtype} "
                                   f"{frame.shape}; the labels are {w}x{h}")
        cv2.cvtColor(frame, cv2.COLOR_BGR2RGBA, dst=self._rgba)
        self._frames.write(self._rgba, viewport=(0, 0, int(k), w, h, 1))
        self.written = max(self.written, int(k) + 1)

    def load(self, frames) -> "LoopPlayback":
        """Write every frame of ``frames`` (clip frames ``first`` on); returns self."""
        for k, frame in enumerate(frames):
            self.write(k, frame)
        return self

    def holds(self, frame: int) -> bool:
        """Whether clip frame ``frame`` is in the texture (a handover can lay it over)."""
        return self.first <= frame < self.first + self.depth

    def draw(self, t: int, dynamism: float = 1.0, hold: tuple[int, float] | None = None) -> None:
        """Output frame ``t`` (taken modulo the loop's length) at ``dynamism`` in [0, 1];
        ``hold`` = (clip frame, weight) lays that frame over it (the picture a loop takes over
        from fades out), a frame the texture must hold."""
        frame, weight = hold if hold is not None else (self.first, 0.0)
        if not self.holds(frame):
            raise RenderInputError(f"clip frame {frame} is not among the loop's "
                                   f"{self.first}..{self.first + self.depth - 1}")
        set_uniforms(self._program, u_t=int(t) % self.length, u_dynamism=float(dynamism),
                     u_hold=int(frame), u_hold_weight=float(weight))
        for unit, texture in enumerate(self._textures):
            texture.use(unit)
        self._fbo.use()
        self._fbo.viewport = (0, 0, *self.size)
        self.ctx.disable(moderngl.BLEND)
        self._vao.render(moderngl.TRIANGLES, vertices=3)
