"""One module per CLI command group; each defines ``register(subparsers)``.

A handler returns the process exit code. Bad input raises :class:`installation.errors.UserError`
(or a subclass of ValueError/OSError that says what is wrong); ``cli.main`` turns it into one line
on stderr and exit code 2, never a traceback.
"""

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends "(default: X)" to an option's help, except where there is no default to show
    (None) or the help already says what the default is."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default is None or "default" in text:
            return text
        return super()._get_help_string(action)
