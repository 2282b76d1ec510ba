"""GET /v1/health: liveness, the job cluster and the slots (answered on the event loop, never behind the
simulation slots or the thread pool); the versions only when ``SENSORIUM_EXPOSE_VERSIONS`` is set."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from service.app.codecs import json_bytes
from service.app.settings import health_report

from ..responses import documented, json_response
from ..schemas import HealthResponse

__all__ = ["router"]

router = APIRouter(prefix="/v1")


@router.get("/health", responses=documented(HealthResponse), summary="Liveness")
async def health(request: Request) -> Response:
    """`{"status": "ok", "slots": ..., "jobs": ...}`; with `SENSORIUM_EXPOSE_VERSIONS=true` also the service's and
    Mitsuba's versions (no other response carries a version)."""
    body = health_report()
    jobs = request.app.state.jobs_started()
    if jobs is not None:
        body["jobs"] = jobs.health()
    slots = request.app.state.slots
    body["slots"] = {"total": slots.count, "in_use": slots.in_use}
    return json_response(json_bytes(body, ascii_only=False))
