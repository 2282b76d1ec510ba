"""Error mapping: every failure becomes a JSON body naming the field; never a traceback."""

from __future__ import annotations

import logging
import uuid

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from service.app import InputError
from service.app.validation import field_error

__all__ = ["error_body", "install"]

log = logging.getLogger("sensorium.api")


def error_body(error: str, items) -> dict:
    """The error body: ``error`` (invalid_request, too_large, http_error or internal_error) and one
    ``{"field", "message"}`` per (field, message) of ``items``."""
    return {"error": error, "detail": [{"field": f, "message": m} for f, m in items]}


def install(app: FastAPI) -> None:
    """Map request validation errors (422), :class:`InputError` (its status: 422 or 413), HTTP errors
    (their status) and anything else (500, logged with an id) to error bodies."""

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        items = []
        for e in exc.errors():
            msg = e.get("msg", "invalid")
            if e.get("type") == "json_invalid":
                items.append(("body", "request body is not valid JSON: " + str(e.get("ctx", {}).get("error", msg))))
                continue
            items.append(field_error(e))
        return JSONResponse(status_code=422, content=error_body("invalid_request", items))

    @app.exception_handler(InputError)
    async def _input(request: Request, exc: InputError):
        kind = "too_large" if exc.status == 413 else "invalid_request"
        return JSONResponse(status_code=exc.status, content=error_body(kind, [(exc.field, exc.message)]))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        return JSONResponse(status_code=exc.status_code, content=error_body("http_error", [("path", str(exc.detail))]))

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception):
        ident = uuid.uuid4().hex[:12]
        log.exception("internal error %s on %s %s", ident, request.method, request.url.path)
        return JSONResponse(
            status_code=500, content=error_body("internal_error", [("server", f"internal error, logged as {ident}")])
        )
