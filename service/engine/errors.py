"""Errors the engine raises for bad input.  The HTTP layer maps them to 4xx bodies."""


class InputError(ValueError):
    """A request field is invalid.

    Parameters
    ----------
    field : str
        Dotted path of the offending field, e.g. ``"sensor.rows"``.
    message : str
        What is wrong, in words a user can act on.
    """

    status = 422

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


class LimitError(InputError):
    """A request would cost more than the configured limits (refused before allocation)."""

    status = 413
