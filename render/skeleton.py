"""A stick figure on a ground grid: motion capture joints drawn for videos and live windows.

Takes plain data: joint positions ``(J, 3)`` in the capture's own units with +y up, and each
joint's parent (-1 for the root). Bones are thin ribbons that face the camera, joints small
squares, both flat-coloured; the ground is a plane at ``ground_y`` with grid lines every
``spacing``; the sky is the clear colour. The camera looks down at the root from behind one
side, from a fixed direction, at a distance that scales with the skeleton's ``height``; by
default it follows the root's ground position, so the figure stays in the middle and the grid
moves under it. Colours are exact (no lighting, no blending, no multisampling), so tests can
find the figure by colour. :meth:`read` gives BGR uint8, top row first, for the video outputs;
:meth:`present` shows the picture in a window (``render.WindowOutput``).
"""
from __future__ import annotations

import moderngl
import numpy as np

from .blit import Blit
from .context import GLContext, check_gl
from .gl_owner import GLOwner

SKY = (0.62, 0.74, 0.86)
GROUND = (0.30, 0.33, 0.30)
GRID = (0.50, 0.54, 0.50)
BONE = (0.95, 0.50, 0.10)
JOINT = (1.00, 0.85, 0.30)

_VERTEX = """#version 330
uniform mat4 u_view_proj;
in vec3 in_position;
in vec3 in_color;
out vec3 v_color;
void main() {
    gl_Position = u_view_proj * vec4(in_position, 1.0);
    v_color = in_color;
}
"""
_FRAGMENT = """#version 330
in vec3 v_color;
out vec4 f_color;
void main() {
    f_color = vec4(v_color, 1.0);
}
"""


def bgr(color: tuple[float, float, float]) -> np.ndarray:
    """A colour of this module as the BGR uint8 that :meth:`SkeletonRenderer.read` gives."""
    return np.rint(np.array(color[::-1]) * 255).astype(np.uint8)


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """The view matrix (4x4, acting on column vectors) of a camera at ``eye`` looking at
    ``target``."""
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / np.tan(np.radians(fov_y_degrees) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


class SkeletonRenderer(GLOwner):
    """Draws one pose per :meth:`draw` into an offscreen target of ``size`` (w, h).

    ``parents``: per joint, its parent's index or -1. ``height``: the figure's size in its
    units (camera distance, bone width and grid spacing follow from it). ``ground_y``: the
    height of the ground plane. ``view_from``: the direction from the target to the camera.
    """

    def __init__(self, context: GLContext | moderngl.Context, parents, size=(640, 360),
                 height: float = 170.0, ground_y: float = 0.0,
                 view_from=(0.6, 0.3, 0.75), fov_y: float = 45.0):
        self.ctx: moderngl.Context = getattr(context, "ctx", context)
        self.size = (int(size[0]), int(size[1]))
        self.parents = np.asarray(parents, np.int64)
        self.bones = np.array([(p, j) for j, p in enumerate(self.parents) if p >= 0], np.int64)
        self.height = float(height)
        self.ground_y = float(ground_y)
        self.spacing = self.height / 2
        view = np.asarray(view_from, np.float64)
        self.offset = view / np.linalg.norm(view) * 2.8 * self.height
        self.projection = perspective(fov_y, self.size[0] / self.size[1], 0.05 * self.height,
                                      40.0 * self.height)
        self.view_proj = np.eye(4)
        self._readback = np.empty((self.size[1], self.size[0], 3), np.uint8)
        GLOwner.__init__(self)
        try:
            self._color = self._own(self.ctx.texture(self.size, 4))
            self._depth = self._own(self.ctx.depth_renderbuffer(self.size))
            check_gl(self.ctx, f"a {self.size[0]}x{self.size[1]} skeleton target")
            self._fbo = self._own(self.ctx.framebuffer(color_attachments=[self._color],
                                                       depth_attachment=self._depth))
            self._program = self._own(self.ctx.program(vertex_shader=_VERTEX,
                                                       fragment_shader=_FRAGMENT))
            self._buffer = self._own(self.ctx.buffer(reserve=1 << 16, dynamic=True))
            self._vao = self._own(self.ctx.vertex_array(
                self._program, [(self._buffer, "3f 3f", "in_position", "in_color")]))
            self._blit = self._own(Blit(self.ctx))
        except BaseException:
            self.release()
            raise

    def camera(self, target) -> np.ndarray:
        """Aim at ``target`` (3,); returns and keeps the view-projection matrix."""
        target = np.asarray(target, np.float64)
        self.eye = target + self.offset
        self.view_proj = self.projection @ look_at(self.eye, target)
        return self.view_proj

    def follow(self, root) -> np.ndarray:
        """The camera for a root at ``root`` (3,): aimed at its ground position, at half the
        figure's height."""
        return self.camera([root[0], self.ground_y + 0.5 * self.height, root[2]])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates (x right, y down from the top row) of world points (..., 3)
        under the current camera."""
        p = np.asarray(points, np.float64)
        clip = p @ self.view_proj[:3, :3].T + self.view_proj[:3, 3]
        w = p @ self.view_proj[3, :3] + self.view_proj[3, 3]
        ndc = clip[..., :2] / w[..., None]
        return np.stack([(ndc[..., 0] + 1) / 2 * self.size[0],
                         (1 - ndc[..., 1]) / 2 * self.size[1]], axis=-1)

    def draw(self, positions: np.ndarray, target=None) -> None:
        """Draw one pose; the camera follows its root unless ``target`` aims it."""
        positions = np.asarray(positions, np.float64)
        if target is None:
            self.follow(positions[0])
        else:
            self.camera(target)
        ground, grid = self._ground()
        figure = self._figure(positions)
        data = np.concatenate([ground, grid, figure]).astype("f4")
        if data.nbytes > self._buffer.size:
            self._buffer.orphan(data.nbytes)
        self._buffer.write(data.tobytes())
        self._fbo.use()
        self._fbo.clear(*SKY, 1.0, depth=1.0)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self._program["u_view_proj"].write(self.view_proj.T.astype("f4").tobytes())
        self._vao.render(moderngl.TRIANGLES, vertices=6, first=0)
        self.ctx.disable(moderngl.DEPTH_TEST)  # the grid lies on the plane: drawn over it
        self._vao.render(moderngl.LINES, vertices=len(grid), first=6)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self._vao.render(moderngl.TRIANGLES, vertices=len(figure), first=6 + len(grid))
        self.ctx.disable(moderngl.DEPTH_TEST)

    def present(self, screen: moderngl.Framebuffer) -> None:
        """Show the last drawn picture on a window's ``screen`` (live playback), letterboxed;
        GL drew it bottom row first, as a window wants it."""
        self._blit.present(self._color, screen, flip=False)

    def read(self) -> np.ndarray:
        """The last drawn picture as BGR uint8 (h, w, 3), top row first."""
        self._fbo.read_into(self._readback, components=3)
        return np.ascontiguousarray(self._readback[::-1, :, ::-1])

    def _ground(self) -> tuple[np.ndarray, np.ndarray]:
        """A plane quad (6 vertices) and grid lines around the camera's target."""
        cx, cz = self.eye[0] - self.offset[0], self.eye[2] - self.offset[2]
        reach = 24 * self.height
        y = self.ground_y
        corners = np.array([[cx - reach, y, cz - reach], [cx + reach, y, cz - reach],
                            [cx + reach, y, cz + reach], [cx - reach, y, cz - reach],
                            [cx + reach, y, cz + reach], [cx - reach, y, cz + reach]])
        plane = np.column_stack([corners, np.tile(GROUND, (6, 1))])
        n = int(np.ceil(reach / self.spacing))
        xs = (np.floor(cx / self.spacing) + np.arange(-n, n + 1)) * self.spacing
        zs = (np.floor(cz / self.spacing) + np.arange(-n, n + 1)) * self.spacing
        lines = []
        for x in xs:
            lines += [[x, y, zs[0]], [x, y, zs[-1]]]
        for z in zs:
            lines += [[xs[0], y, z], [xs[-1], y, z]]
        lines = np.array(lines)
        return plane, np.column_stack([lines, np.tile(GRID, (len(lines), 1))])

    def _figure(self, p: np.ndarray) -> np.ndarray:
        """Triangles: a camera-facing ribbon per bone, a camera-facing square per joint."""
        tris = []
        half = 0.012 * self.height
        if len(self.bones):
            a, b = p[self.bones[:, 0]], p[self.bones[:, 1]]
            to_eye = self.eye - (a + b) / 2
            side = np.cross(b - a, to_eye)
            norm = np.linalg.norm(side, axis=1, keepdims=True)
            side = np.where(norm > 1e-12, side / np.maximum(norm, 1e-12), 0.0) * half
            quad = np.stack([a - side, a + side, b + side, a - side, b + side, b - side], 1)
            tris.append(np.concatenate([quad.reshape(-1, 3),
                                        np.tile(BONE, (quad.shape[0] * 6, 1))], axis=1))
        forward = self.eye - p.mean(0)
        forward /= np.linalg.norm(forward)
        right = np.cross([0.0, 1.0, 0.0], forward)
        right /= np.linalg.norm(right)
        up = np.cross(forward, right)
        r, u = right * 1.8 * half, up * 1.8 * half
        # joints slightly towards the camera, so they sit on the bones they join
        c = p + forward * 2 * half
        quad = np.stack([c - r - u, c + r - u, c + r + u, c - r - u, c + r + u, c - r + u], 1)
        tris.append(np.concatenate([quad.reshape(-1, 3), np.tile(JOINT, (len(p) * 6, 1))],
                                   axis=1))
        return np.concatenate(tris)

