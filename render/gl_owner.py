"""What every class that makes moderngl objects shares: it owns them and releases them.

moderngl objects are not freed by garbage collection in a long run; each owner keeps what it
made and releases it, newest first, on :meth:`release` or at the end of a ``with`` block.
"""
from __future__ import annotations


class GLOwner:
    """Keeps the GL objects made through :meth:`_own`; ``self.ctx`` is the context."""

    def __init__(self) -> None:
        self._resources: list = []

    def _own(self, resource):
        self._resources.append(resource)
        return resource

    def _release_more(self) -> None:
        """Hook: objects a subclass keeps apart (released before the owned ones)."""

    def release(self) -> None:
        """Release every GL object made (not the context); safe to call twice."""
        if self._resources:  # moderngl rebinds the bound framebuffer later: not a deleted one
            self.ctx.detect_framebuffer(0).use()
        self._release_more()
        for resource in reversed(self._resources):
            resource.release()
        self._resources.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.release()
