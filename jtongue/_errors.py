"""Exceptions of the public API."""


class InputError(ValueError):
    """Bad user input; the message names the field or file and what is wrong."""
