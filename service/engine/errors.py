"""Errors the engine raises for bad input.  The HTTP layer maps them to 4xx bodies.

:class:`InputError` carries status 422 (Unprocessable Content) and :class:`LimitError` 413 (Content Too
Large), the HTTP semantics of RFC 9110 §15.5.21 and §15.5.14.

References
----------
Fielding, R., Nottingham, M. & Reschke, J. (Eds.) (2022). HTTP Semantics. RFC 9110, Internet Engineering
Task Force. https://doi.org/10.17487/RFC9110
"""

__all__ = ["InputError", "LimitError"]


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

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


class LimitError(InputError):
    """A request would cost more than the configured limits (refused before allocation)."""

    status = 413
