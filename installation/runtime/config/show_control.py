"""What [display] says about show control: the soft edges (``blend``) and the outputs beside
the main one (``outputs = ["window", "ndi"]``, ``ndi_name``).

Apart from the other sections because the checks belong together: a blend is judged against
the viewport it ramps (the display's size here; a [sync] viewport's w x h where a canvas is
shared), with the same words the renderer uses (:meth:`render.blend.EdgeBlend.problem`).
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from installation.runtime.config.values import Section

MAIN_OUTPUTS = ("window", "headless", "video", "png")
OutputName = Literal["window", "headless", "video", "png", "ndi"]


class BlendSection(Section):
    """``blend = { left = PX, right = PX, top = PX, bottom = PX, gamma = 2.2 }``: band widths
    in output pixels; the bounds' messages come from :func:`blend_problem`."""
    left: int = 0
    right: int = 0
    top: int = 0
    bottom: int = 0
    gamma: float = Field(2.2, gt=0, le=10)

    def edge_blend(self):
        from render.blend import EdgeBlend  # render loads GL modules: only when needed
        return EdgeBlend(self.left, self.right, self.top, self.bottom, self.gamma)


def blend_problem(blend: BlendSection | None, size: tuple[int, int]) -> str | None:
    """Why ``blend`` cannot ramp a viewport of ``size``, or None."""
    return None if blend is None else blend.edge_blend().problem(size)


def main_output(outputs: list[str]) -> tuple[str | None, str | None]:
    """(the main output named in ``outputs``, or a problem): at most one of the main kinds,
    no name twice; only extra outputs means a headless main one."""
    if len(set(outputs)) != len(outputs):
        return None, f"names an output twice ({outputs}); list each once"
    mains = [name for name in outputs if name in MAIN_OUTPUTS]
    if len(mains) > 1:
        return None, (f"names {' and '.join(mains)}; one of {', '.join(MAIN_OUTPUTS)} at most, "
                      "with \"ndi\" beside it")
    return (mains[0] if mains else "headless"), None
