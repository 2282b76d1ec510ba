"""GET /v1/health."""

from fastapi import APIRouter

from service.app.settings import VERSION

from ..schemas import HealthResponse

router = APIRouter(prefix="/v1")


@router.get("/health", response_model=HealthResponse, summary="Liveness")
def health() -> HealthResponse:
    return HealthResponse(status="ok", version=VERSION)
