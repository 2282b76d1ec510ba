"""What the routers share to answer: the documented responses of a route and the Response objects that carry
bytes the application layer encoded.

:func:`documented` builds a route's ``responses=``: the 200 entry naming its schema (and the other media
types it can return) followed by its error responses (:func:`error_responses`, bodies
:class:`api.schemas.ErrorResponse`).  :func:`json_response` and :func:`media_response` wrap encoded bytes,
unchanged, in a :class:`fastapi.Response`; :func:`timing` and :func:`inline` are the two headers routes add.
"""

from __future__ import annotations

import time
from typing import Any

from fastapi.responses import Response

from service.app.codecs import MEDIA_TYPES

from .schemas import ErrorResponse

__all__ = [
    "ERRORS",
    "TIMING_HEADER",
    "documented",
    "error_responses",
    "inline",
    "json_response",
    "media_response",
    "since",
    "timing",
]

TIMING_HEADER = "X-Sensorium-Timing-s"


def error_responses(
    *, not_found: str | None = None, too_large: str = "request too large for the configured limits"
) -> dict[int | str, dict[str, Any]]:
    """The error responses of a route: 400, 404 (when ``not_found`` says what is missing), 413, 422 and 500."""
    out: dict[int | str, dict[str, Any]] = {
        400: {
            "model": ErrorResponse,
            "description": "a body that cannot be parsed (nested deeper than the JSON parser allows, an unsupported "
            "Content-Encoding such as gzip); `field` is `body`",
        }
    }
    if not_found is not None:
        out[404] = {"model": ErrorResponse, "description": not_found}
    out[413] = {"model": ErrorResponse, "description": too_large}
    out[422] = {"model": ErrorResponse, "description": "invalid request; `field` names what is wrong"}
    out[500] = {"model": ErrorResponse, "description": "internal error (logged; no traceback)"}
    out[503] = {
        "model": ErrorResponse,
        "description": "busy: no simulation slot freed in time, or the service is stopping (Retry-After says when)",
    }
    return out


#: the error responses of a route that can refuse a request as too large or invalid
ERRORS = error_responses()


def documented(
    model: type,
    description: str | None = None,
    media: tuple[str, ...] = (),
    errors: dict[int | str, dict[str, Any]] | None = None,
) -> dict[int | str, dict[str, Any]]:
    """``responses=`` of a route: 200 with the JSON schema ``model`` (and the other ``media`` types it
    returns, e.g. "image/png"), then ``errors`` (none if None)."""
    ok: dict[str, Any] = {"model": model}
    if media:
        ok["content"] = {m: {"schema": {"type": "string", "format": "binary"}} for m in media}
    if description is not None:
        ok["description"] = description
    return {200: ok, **(errors or {})}


def since(started: float) -> float:
    """Seconds since ``started`` (a :func:`time.perf_counter` reading)."""
    return time.perf_counter() - started


def timing(seconds: float) -> dict[str, str]:
    """The timing header: wall time of the request's work, seconds."""
    return {TIMING_HEADER: f"{seconds:.6f}"}


def inline(filename: str) -> dict[str, str]:
    """The header naming a file shown inline."""
    return {"Content-Disposition": f'inline; filename="{filename}"'}


def json_response(body: bytes, headers: dict[str, str] | None = None, status_code: int = 200) -> Response:
    """``body`` (encoded JSON) as an application/json response."""
    return Response(content=body, media_type="application/json", status_code=status_code, headers=headers)


def media_response(body: bytes, fmt: str, headers: dict[str, str] | None = None) -> Response:
    """``body`` encoded in ``fmt`` (json, exr or png) with that format's media type."""
    return Response(content=body, media_type=MEDIA_TYPES[fmt], headers=headers)
