"""What the routers share to answer: the documented responses of a route and the Response objects that carry
bytes the application layer encoded.

:func:`documented` builds a route's ``responses=``: the 200 entry naming its schema (and the other media
types it can return) followed by its error responses (:func:`error_responses`, bodies
:class:`api.schemas.ErrorResponse`).  :func:`json_response` and :func:`media_response` wrap encoded bytes,
unchanged, in a :class:`fastapi.Response` — a body of :data:`STREAM_MIN_BYTES` or more is streamed in
:data:`STREAM_CHUNK_BYTES` slices (with its Content-Length), so the server sends it as the client reads
instead of copying all of it into the socket's buffer; :func:`file_response` streams a temporary file and
closes it.  :func:`timing` and :func:`inline` are the two headers routes add.
"""

from __future__ import annotations

import time
from collections.abc import AsyncIterator, Iterator
from typing import IO, Any

from fastapi.responses import Response, StreamingResponse

from service.app.codecs import MEDIA_TYPES

from .schemas import ErrorResponse

__all__ = [
    "ERRORS",
    "TIMING_HEADER",
    "STREAM_CHUNK_BYTES",
    "STREAM_MIN_BYTES",
    "documented",
    "error_responses",
    "file_response",
    "inline",
    "json_response",
    "media_response",
    "since",
    "timing",
]

TIMING_HEADER = "X-Sensorium-Timing-s"
#: bodies of this many bytes or more are streamed
STREAM_MIN_BYTES = 1 << 20
#: the slices a streamed body is sent in
STREAM_CHUNK_BYTES = 1 << 20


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


def _body(body: bytes, media_type: str, headers: dict[str, str] | None, status_code: int = 200) -> Response:
    if len(body) < STREAM_MIN_BYTES:
        return Response(content=body, media_type=media_type, status_code=status_code, headers=headers)

    async def slices() -> AsyncIterator[memoryview]:
        view = memoryview(body)
        for i in range(0, len(view), STREAM_CHUNK_BYTES):
            yield view[i : i + STREAM_CHUNK_BYTES]

    head = {**(headers or {}), "Content-Length": str(len(body))}
    return StreamingResponse(slices(), media_type=media_type, status_code=status_code, headers=head)


def json_response(body: bytes, headers: dict[str, str] | None = None, status_code: int = 200) -> Response:
    """``body`` (encoded JSON) as an application/json response."""
    return _body(body, "application/json", headers, status_code)


def media_response(body: bytes, fmt: str, headers: dict[str, str] | None = None) -> Response:
    """``body`` encoded in ``fmt`` (json, exr or png) with that format's media type."""
    return _body(body, MEDIA_TYPES[fmt], headers)


def file_response(f: IO[bytes], size: int, fmt: str, headers: dict[str, str] | None = None) -> Response:
    """The ``size`` bytes of the open temporary file ``f`` (read from its start, closed when sent or when the
    client goes away) with the media type of ``fmt``."""

    def chunks() -> Iterator[bytes]:
        with f:
            f.seek(0)
            while chunk := f.read(STREAM_CHUNK_BYTES):
                yield chunk

    head = {**(headers or {}), "Content-Length": str(size)}
    return StreamingResponse(chunks(), media_type=MEDIA_TYPES[fmt], headers=head)
