"""GET /v1/health: liveness and the service's version."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from service.app.codecs import json_bytes
from service.app.settings import VERSION

from ..responses import documented, json_response
from ..schemas import HealthResponse

__all__ = ["router"]

router = APIRouter(prefix="/v1")


@router.get("/health", responses=documented(HealthResponse), summary="Liveness")
def health() -> Response:
    return json_response(json_bytes({"status": "ok", "version": VERSION}, ascii_only=False))
