"""Errors of the render package: :class:`RenderError` is the root, and each error is also the
builtin it resembles. The command line prints any RenderError as one line."""


class RenderError(Exception):
    """The root of the render package's errors."""


class RenderInputError(RenderError, ValueError):
    """What was asked cannot be drawn or shown here (a monitor that is not connected, a video
    suffix no codec writes, more sprite frames than this GL holds)."""
