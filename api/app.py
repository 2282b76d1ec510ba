"""The FastAPI application factory: the routers, the error mapping, the request-body limit, the slots
bounding the simulations that run at once (``app.state.slots``: a request that gets none within
``slot_wait_s`` is answered 503), the guard that turns large synchronous requests into jobs and stops a
synchronous request at its deadline or when its client goes away (:class:`SyncGuard`), and the job service
(``app.state.jobs()``, started on first use), with the limits in ``app.state.limits``."""

from __future__ import annotations

import asyncio
import contextlib
import json
import sys
import threading
import time

import anyio
from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from service.app import Limits
from service.app import scenes as scenes_app
from service.app.integration import integrator_override, warm_kernels_in_background
from service.app.jobs import (
    Cancelled,
    CancelToken,
    JobNotFound,
    JobService,
    ResultUnavailable,
    ServiceBusy,
    Slots,
    TiledIntegrator,
    local_map,
    preflight,
)
from service.app.settings import VERSION, Settings, get_settings

from . import errors
from .routers import analysis as analysis_router
from .routers import filters as filters_router
from .routers import health, jobs, retina, scenes, sensors, simulate, viewer
from .routers import sampling as sampling_router

__all__ = ["BodyLimit", "SyncGuard", "app", "create_app"]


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
        # a colon per key at least: only a body with many colons is parsed here (off the event loop) to count keys
        if payload.count(b":") > errors.MAX_JSON_KEYS and await anyio.to_thread.run_sync(errors.too_many_keys, payload):
            return await self._reply(send, 413, "body", f"the JSON body has more than {errors.MAX_JSON_KEYS} keys")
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


#: synchronous endpoints whose cost is checked against ``sync_max_samples`` (path → job kind)
_GUARDED = {"/v1/captures": "capture", "/v1/displays": "display"}


class SyncGuard:
    """ASGI middleware for the synchronous simulations (inside :class:`BodyLimit`, which buffers the body).

    - A capture or display whose cost (Monte Carlo samples) exceeds ``sync_max_samples`` is queued as a job
      and answered 202 with it and ``Location`` — or 413 naming the limit if the client sent
      ``X-Sensorium-Mode: sync``;
    - every other synchronous request integrates tile by tile under a :class:`CancelToken` that is set when
      the client disconnects or ``request_deadline_s`` passes: the work stops at the next tile boundary.
    """

    def __init__(self, app, settings: Settings, jobs_of, limits_of) -> None:
        self.app = app
        self.settings = settings
        self.jobs_of = jobs_of
        self.limits_of = limits_of

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope.get("method") != "POST":
            return await self.app(scope, receive, send)
        kind = _GUARDED.get(scope.get("path", ""))
        first = None
        if kind is not None:
            first = await receive()
            queued = await self._maybe_job(scope, kind, first.get("body", b""), send)
            if queued:
                return
        token = CancelToken(deadline_s=time.monotonic() + self.settings.request_deadline_s)
        token.deadline_reason = f"the request ran past request_deadline_s = {self.settings.request_deadline_s:g} s"
        disconnected = asyncio.Event()
        pending = [first] if first is not None else []

        async def replay():
            if pending:
                return pending.pop()
            if first is None:
                return await receive()
            await disconnected.wait()  # only the watcher reads the connection after the body
            return {"type": "http.disconnect"}

        async def watch():
            while True:
                message = await receive()
                if message["type"] == "http.disconnect":
                    disconnected.set()
                    token.cancel("client disconnected")
                    return

        watcher = asyncio.ensure_future(watch()) if first is not None else None
        integrator = TiledIntegrator(local_map(token, workers=self.limits_of().workers))
        try:
            with integrator_override(integrator):
                await self.app(scope, replay, send)
        finally:
            if watcher is not None:
                watcher.cancel()
                with contextlib.suppress(BaseException):
                    await watcher

    async def _maybe_job(self, scope, kind: str, body: bytes, send) -> bool:
        """Queue the request as a job if it costs more than ``sync_max_samples``; True if answered here."""
        try:
            request = json.loads(body)
            canonical, cost = await anyio.to_thread.run_sync(preflight, kind, request, self.limits_of(), "")
        except Exception:  # noqa: BLE001  (invalid or refused: the endpoint answers with the precise error)
            return False
        limit = self.settings.sync_max_samples
        if cost <= limit:
            return False
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers") or []}
        if headers.get("x-sensorium-mode", "").lower() == "sync":
            detail = f"{cost} samples exceed sync_max_samples = {limit} for a synchronous request; submit it as a job"
            await _send_json(send, 413, errors.error_body("too_large", [("sync_max_samples", detail)]))
            return True
        try:
            view = await anyio.to_thread.run_sync(self.jobs_of().submit_now, kind, canonical)
        except ServiceBusy as exc:
            body_ = errors.error_body("service_busy", [(exc.field, exc.message)])
            await _send_json(send, 503, body_, {"retry-after": str(exc.retry_after_s)})
            return True
        await _send_json(send, 202, view, {"location": view["links"]["self"]})
        return True


async def _send_json(send, status: int, body: dict, headers: dict[str, str] | None = None) -> None:
    data = json.dumps(body, separators=(",", ":")).encode()
    raw = [(b"content-type", b"application/json"), (b"content-length", str(len(data)).encode())]
    raw += [(k.encode(), v.encode()) for k, v in (headers or {}).items()]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": data})


def _install_job_errors(app: FastAPI) -> None:
    """503 with Retry-After (busy), 404 (no such job), 409/410 (no result), and a stopped synchronous request."""

    @app.exception_handler(ServiceBusy)
    async def _busy(request: Request, exc: ServiceBusy):
        body = errors.error_body("service_busy", [(exc.field, exc.message)])
        return JSONResponse(status_code=503, content=body, headers={"Retry-After": str(exc.retry_after_s)})

    @app.exception_handler(JobNotFound)
    async def _missing(request: Request, exc: JobNotFound):
        return JSONResponse(status_code=404, content=errors.error_body("not_found", [(exc.field, exc.message)]))

    @app.exception_handler(ResultUnavailable)
    async def _unavailable(request: Request, exc: ResultUnavailable):
        kind = "result_gone" if exc.status == 410 else "not_ready"
        return JSONResponse(status_code=exc.status, content=errors.error_body(kind, [(exc.field, exc.message)]))

    @app.exception_handler(Cancelled)
    async def _stopped(request: Request, exc: Cancelled):
        body = errors.error_body("stopped", [("request", f"{exc.reason}; submit long work as a job (POST /v1/jobs)")])
        return JSONResponse(status_code=503, content=body, headers={"Retry-After": "1"})


#: the GIL switch interval of the API process, seconds (see create_app)
GIL_SWITCH_INTERVAL_S = 0.001


def create_app(
    limits: Limits | None = None,
    max_body_bytes: int | None = None,
    max_concurrent: int | None = None,
    settings: Settings | None = None,
    job_service: JobService | None = None,
) -> FastAPI:
    """Build the app.  ``limits``, ``max_body_bytes`` and ``max_concurrent`` default to ``settings``, by
    default the service's (:func:`service.app.settings.get_settings`); ``job_service`` defaults to one made
    from them on first use."""
    settings = settings or get_settings()
    # the event loop (health checks, polls, job events) waits at most this long for the GIL while simulation
    # threads hold it (CPython's default is 5 ms; a handful of busy threads then delay it by tens of ms)
    sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_INTERVAL_S))
    warm_kernels_in_background()  # the compiled kernels load in the background (benchmarks/bench_perf_coldstart.py)
    max_body_bytes = settings.max_body_bytes if max_body_bytes is None else max_body_bytes
    max_concurrent = settings.max_concurrent if max_concurrent is None else max_concurrent
    made: list[JobService] = [job_service] if job_service is not None else []
    lock = threading.Lock()

    def jobs_of() -> JobService:
        with lock:
            if not made:
                made.append(JobService(settings, app.state.limits))
            return made[0]

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        await anyio.to_thread.run_sync(jobs_of)  # records read back, interrupted jobs queued again
        yield
        if made:
            await anyio.to_thread.run_sync(made[0].close)

    app = FastAPI(
        title="Sensorium",
        version=VERSION,
        description="Physical simulation of imagers and displays: Monte Carlo imager integrals with "
        "per-photosite standard errors; displays as continuous light sources.",
        docs_url=None,  # /docs and /redoc from local assets (api/routers/viewer.py), so they work offline
        redoc_url=None,
        lifespan=lifespan,
    )
    app.state.limits = limits or settings
    app.state.slots = Slots(max_concurrent, settings.slot_wait_s)
    app.state.jobs = jobs_of
    app.state.jobs_started = lambda: made[0] if made else None
    scenes_app.clean_leftovers()  # partial uploads and scratch files of killed processes
    errors.install(app)
    _install_job_errors(app)
    app.add_middleware(SyncGuard, settings=settings, jobs_of=jobs_of, limits_of=lambda: app.state.limits)
    app.add_middleware(BodyLimit, max_body_bytes=max_body_bytes)

    app.include_router(health.router)
    app.include_router(jobs.router)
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
