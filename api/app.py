"""The FastAPI application factory: the routers, the error mapping, the request-body limit and the slots
bounding the simulations that run at once (``app.state.slots``), with the limits in ``app.state.limits``."""

from __future__ import annotations

import json
import threading

from fastapi import FastAPI

from service.app import Limits
from service.app.settings import VERSION, get_settings

from . import errors
from .routers import analysis as analysis_router
from .routers import filters as filters_router
from .routers import health, retina, scenes, sensors, simulate, viewer
from .routers import sampling as sampling_router

__all__ = ["BodyLimit", "app", "create_app"]


class BodyLimit:
    """ASGI middleware refusing request bodies over ``max_body_bytes`` with 413, whether or not the
    client sent a Content-Length (chunked bodies are counted as they arrive)."""

    def __init__(self, app, max_body_bytes: int):
        self.app = app
        self.max = max_body_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None:
            try:
                declared = int(length)
            except ValueError:
                return await self._reply(send, 400, "content-length", "not an integer")
            if declared > self.max:
                return await self._reply(send, 413, "body", f"request body exceeds {self.max} bytes")
        # read the whole body first (the app would read it anyway), counting as it arrives
        chunks, seen = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            body = message.get("body", b"")
            seen += len(body)
            if seen > self.max:
                return await self._reply(send, 413, "body", f"request body exceeds {self.max} bytes")
            chunks.append(body)
            if not message.get("more_body", False):
                break
        payload = b"".join(chunks)
        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": payload, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    @staticmethod
    async def _reply(send, status, field, message):
        kind = "too_large" if status == 413 else "invalid_request"
        body = json.dumps(errors.error_body(kind, [(field, message)])).encode()
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())],
            }
        )
        await send({"type": "http.response.body", "body": body})


def create_app(
    limits: Limits | None = None, max_body_bytes: int | None = None, max_concurrent: int | None = None
) -> FastAPI:
    """Build the app.  ``limits``, ``max_body_bytes`` and ``max_concurrent`` default to the service's
    settings (:func:`service.app.settings.get_settings`)."""
    settings = get_settings()
    max_body_bytes = settings.max_body_bytes if max_body_bytes is None else max_body_bytes
    max_concurrent = settings.max_concurrent if max_concurrent is None else max_concurrent
    app = FastAPI(
        title="Sensorium",
        version=VERSION,
        description="Physical simulation of imagers and displays: Monte Carlo imager integrals with "
        "per-photosite standard errors; displays as continuous light sources.",
        docs_url=None,  # /docs and /redoc from local assets (api/routers/viewer.py), so they work offline
        redoc_url=None,
    )
    app.state.limits = limits or settings
    app.state.slots = threading.BoundedSemaphore(max_concurrent)
    errors.install(app)
    app.add_middleware(BodyLimit, max_body_bytes=max_body_bytes)

    app.include_router(health.router)
    app.include_router(simulate.router)
    app.include_router(sampling_router.router)
    app.include_router(filters_router.router)
    app.include_router(analysis_router.router)
    app.include_router(sensors.router)
    app.include_router(scenes.router)
    app.include_router(retina.router)
    viewer.install(app)
    return app


app = create_app()
