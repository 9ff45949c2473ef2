"""Draw (part of) a texture across a viewport: the renderer's scaling pass and a window's
presentation are the same operation, so they share this one program."""
from __future__ import annotations

import moderngl

from .geometry import Placement, place
from .programs import fullscreen_program


class Blit:
    """Draws a texture into a framebuffer at a :class:`~render.geometry.Placement`."""

    def __init__(self, ctx: moderngl.Context):
        self._ctx = ctx
        self._program, self._vao = fullscreen_program(ctx, "blit.frag.glsl", u_image=0)

    def draw(self, texture: moderngl.Texture, target: moderngl.Framebuffer,
             placement: Placement, flip: bool = False) -> None:
        """Clear ``target`` to black and draw ``texture`` at ``placement``.

        ``flip`` puts the image's top row at the top of a window (whose row 0 is its bottom);
        the viewport's y is flipped to match.
        """
        x, y, w, h = placement.viewport
        if flip:
            y = target.height - y - h
        target.use()
        target.clear(0.0, 0.0, 0.0, 1.0)
        target.viewport = (x, y, w, h)
        self._program["u_uv"] = placement.uv
        self._program["u_flip"] = flip
        texture.use(0)
        self._ctx.disable(moderngl.BLEND)
        self._vao.render(moderngl.TRIANGLES, vertices=3)

    def present(self, texture: moderngl.Texture, screen: moderngl.Framebuffer,
                flip: bool) -> None:
        """Show a whole picture on a window's ``screen``, letterboxed to its size. ``flip``:
        the texture holds the picture top row first (an upload), not as GL drew it."""
        self.draw(texture, screen, place(texture.size, screen.size, "letterbox"), flip=flip)

    def release(self) -> None:
        self._vao.release()
        self._program.release()
