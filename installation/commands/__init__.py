"""One module per CLI command group; each defines ``register(subparsers)``.

A handler returns the process exit code. Bad input raises :class:`installation.errors.UserError`
(or a subclass of ValueError/OSError that says what is wrong); ``cli.main`` turns it into one line
on stderr and exit code 2, never a traceback.
"""
