"""The installation package's errors: what reaches a person at the command line as one line.

:class:`InstallationError` is the root; ``cli.main`` catches it (and the capture and render
packages' roots) and prints one line with exit code 2. Anything else keeps its traceback: it is
a bug. Each concrete error is also the builtin it resembles, so code that catches a
``ValueError`` or an ``OSError`` keeps working.
"""


class InstallationError(Exception):
    """The root: a message for a person, saying what is wrong and what to do."""


class UserError(InstallationError, ValueError):
    """Bad input (an option, a file's contents, a config value): exit code 2."""


class CannotWrite(InstallationError, OSError):
    """A file the person asked for could not be written (a full disk, a folder that takes no
    files); whatever was partly written is removed."""
