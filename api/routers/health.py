"""GET /v1/health: liveness, the service's version and its job cluster (answered on the event loop, never
behind the simulation slots or the thread pool)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from service.app.codecs import json_bytes
from service.app.settings import VERSION

from ..responses import documented, json_response
from ..schemas import HealthResponse

__all__ = ["router"]

router = APIRouter(prefix="/v1")


@router.get("/health", responses=documented(HealthResponse), summary="Liveness")
async def health(request: Request) -> Response:
    body = {"status": "ok", "version": VERSION}
    jobs = request.app.state.jobs_started()
    if jobs is not None:
        body["jobs"] = jobs.health()
    slots = request.app.state.slots
    body["slots"] = {"total": slots.count, "in_use": slots.in_use}
    return json_response(json_bytes(body, ascii_only=False))
