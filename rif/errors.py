"""The one error type for bad input: the CLI turns it into one line and exit code 2."""


class InputError(ValueError):
    """Input that cannot be used (a file, a parameter, a light); the message says
    what was wrong, with the value, and what to do."""
