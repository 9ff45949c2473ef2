"""Errors that reach the person at the command line as one clear line."""


class UserError(Exception):
    """Bad input: the message says what is wrong and what to do. Exit code 2."""
