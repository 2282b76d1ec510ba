"""POST /v1/sampling/patterns: a sample pattern over the unit square and its spectrum."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.app import sampling

from ..responses import ERRORS, documented, json_response, media_response
from ..schemas_sampling import PatternRequest, PatternResponse

__all__ = ["router"]

router = APIRouter(prefix="/v1")


@router.post(
    "/sampling/patterns",
    responses=documented(
        PatternResponse, "the points and spectrum (JSON), or a plot of both (format=png)", ("image/png",), ERRORS
    ),
    summary="Sample pattern and spectrum",
)
def pattern(
    body: PatternRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png (a plot)"),
) -> Response:
    """Points of one pattern of a sampler over the unit square, with its radially averaged periodogram."""
    with request.app.state.slots:
        result = sampling.pattern(body, request.app.state.limits, output_format=format)
        if format == "png":
            return media_response(result.to_png(), "png")
    return json_response(result.to_json())
