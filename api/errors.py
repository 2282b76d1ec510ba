"""Error mapping: every failure becomes a JSON body naming the field; never a traceback."""

from __future__ import annotations

import json
import logging
import re
import uuid

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from service.app import InputError
from service.app.validation import field_error

__all__ = ["MAX_ERROR_ITEMS", "error_body", "install"]

_METHODS = {"get", "put", "post", "delete", "patch", "options", "head", "trace"}

#: most object keys in one JSON request body (a 3-D scene dictionary has at most 20 000 objects and properties);
#: beyond, the body is refused (413) before validation, which would build one error per unknown key
MAX_JSON_KEYS = 65536


def too_many_keys(payload: bytes) -> bool:
    """Whether the JSON ``payload`` has more than :data:`MAX_JSON_KEYS` object keys in all (False if it is not
    JSON: the parser's own error is reported later)."""
    count = 0

    def hook(pairs):
        nonlocal count
        count += len(pairs)
        if count > MAX_JSON_KEYS:
            raise OverflowError
        return None

    try:
        json.loads(payload, object_pairs_hook=hook)
    except OverflowError:
        return True
    except (ValueError, RecursionError, UnicodeDecodeError):
        return False
    return False


#: most ``detail`` items in one error body; the rest are counted in ``omitted``
MAX_ERROR_ITEMS = 20

log = logging.getLogger("sensorium.api")


def error_body(error: str, items, omitted: int = 0) -> dict:
    """The error body: ``error`` (invalid_request, too_large, http_error or internal_error) and one
    ``{"field", "message"}`` per (field, message) of ``items`` (at most :data:`MAX_ERROR_ITEMS`); when items
    were left out, ``omitted`` says how many."""
    items = list(items)
    omitted += max(0, len(items) - MAX_ERROR_ITEMS)
    body: dict = {"error": error, "detail": [{"field": f, "message": m} for f, m in items[:MAX_ERROR_ITEMS]]}
    if omitted:
        body["omitted"] = omitted
    return body


def _allowed(request: Request) -> str:
    """The methods the schema documents for the path of ``request`` (Starlette's own Allow names only the first
    route that matched): those of the path that is exactly this one, else of the templated paths matching it;
    HEAD wherever GET is served."""
    path = request.url.path
    paths = request.app.openapi().get("paths", {})
    exact = paths.get(path)
    if exact is not None:
        chosen = [exact]
    else:
        chosen = [
            ops for tpl, ops in paths.items() if re.fullmatch(re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(tpl)), path)
        ]
    methods = {m.upper() for ops in chosen for m in ops if m in _METHODS}
    if "GET" in methods:
        methods.add("HEAD")
    return ", ".join(sorted(methods))


def install(app: FastAPI) -> None:
    """Map request validation errors (422), :class:`InputError` (its status: 422 or 413), HTTP errors
    (their status) and anything else (500, logged with an id) to error bodies."""

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        errs = exc.errors()
        items = []
        for e in errs[:MAX_ERROR_ITEMS]:
            msg = e.get("msg", "invalid")
            if e.get("type") == "json_invalid":
                items.append(("body", "request body is not valid JSON: " + str(e.get("ctx", {}).get("error", msg))))
                continue
            items.append(field_error(e))
        omitted = max(0, len(errs) - MAX_ERROR_ITEMS)
        return JSONResponse(status_code=422, content=error_body("invalid_request", items, omitted))

    @app.exception_handler(InputError)
    async def _input(request: Request, exc: InputError):
        kind = "too_large" if exc.status == 413 else "invalid_request"
        return JSONResponse(status_code=exc.status, content=error_body(kind, [(exc.field, exc.message)]))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        # 400: a body FastAPI could not parse (too deeply nested, an unsupported content-encoding, ...);
        # 405 keeps Starlette's Allow header (RFC 9110 §15.5.6)
        headers = getattr(exc, "headers", None)
        if exc.status_code == 400:
            kind, field = "invalid_request", "body"
        else:
            kind, field = "http_error", "method" if exc.status_code == 405 else "path"
        if exc.status_code == 405:
            headers = {**(headers or {}), "Allow": _allowed(request)}
        return JSONResponse(
            status_code=exc.status_code, content=error_body(kind, [(field, str(exc.detail))]), headers=headers
        )

    @app.exception_handler(MemoryError)
    async def _memory(request: Request, exc: MemoryError):
        # a request that got past the cost limits but still needs more memory than this process may have (an
        # address-space limit, a container's): refused, logged, the process keeps serving
        ident = uuid.uuid4().hex[:12]
        log.error("out of memory %s on %s %s: %s", ident, request.method, request.url.path, exc)
        return JSONResponse(
            status_code=413,
            content=error_body(
                "too_large", [("body", f"the request needs more memory than the service may use (logged as {ident})")]
            ),
        )

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception):
        ident = uuid.uuid4().hex[:12]
        log.exception("internal error %s on %s %s", ident, request.method, request.url.path)
        return JSONResponse(
            status_code=500, content=error_body("internal_error", [("server", f"internal error, logged as {ident}")])
        )
