"""/v1/jobs: submit a simulation (or a sweep of them) as a job, follow it, fetch its result, cancel or delete
it.  The work is the application layer's (:class:`service.app.jobs.JobService`); this module only maps HTTP
to it (docs/jobs.md)."""

from __future__ import annotations

import asyncio
from typing import Any, Literal

from fastapi import APIRouter, Body, Header, Query, Request
from fastapi.responses import Response, StreamingResponse
from pydantic import BaseModel, ConfigDict, Field

from service.app.codecs import json_bytes
from service.app.jobs import KINDS, JobNotFound, JobService

from ..responses import error_responses, inline, json_response, media_response

__all__ = ["JobSubmission", "router"]

router = APIRouter(prefix="/v1", tags=["jobs"])

_TERMINAL = ("succeeded", "failed", "cancelled")
_ERRORS = {
    **error_responses(not_found="no such job"),
    503: {
        **error_responses()[503],
        "description": "the job queue is full or the service is stopping (Retry-After says when to retry)",
    },
}


class JobSubmission(BaseModel):
    """A job: the request body of a synchronous endpoint, its kind, and optionally a sweep."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal[tuple(KINDS)] = Field(  # type: ignore[valid-type]
        ..., description="capture, display, characterize, mosaic, pattern or aliasing"
    )
    request: dict[str, Any] = Field(..., description="the body the synchronous endpoint of this kind takes")
    sweep: dict[str, list[Any]] | None = Field(
        None,
        description='dotted request fields and their values, e.g. {"sensor.pitch_m": [3e-6, 5e-6]}: one child job '
        "per combination (Cartesian product)",
    )
    reuse: bool = Field(True, description="reuse the stored result of an identical earlier request (same seed)")


class JobView(BaseModel):
    """A job as GET /v1/jobs/{id} returns it (docs/jobs.md): times in seconds since the epoch."""

    model_config = ConfigDict(extra="allow")

    id: str
    kind: str
    state: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    created_s: float = Field(..., description="submission time, s since the epoch")
    started_s: float | None = Field(None, description="start of the first run, s since the epoch")
    finished_s: float | None = Field(None, description="end, s since the epoch")
    progress: dict[str, Any] = Field(
        ..., description="fraction (0–1, of integration tiles), tiles_done, tiles, samples_done, elapsed_s, eta_s"
    )
    plan: dict[str, Any] | None = None
    timings_s: dict[str, Any] | None = Field(None, description="stage wall times, s")
    summary: dict[str, Any] | None = Field(
        None, description="mean, estimated_rmse, saturation_fraction, timing_s of the result"
    )
    error: dict[str, Any] | None = Field(None, description="the error body if it failed or was cancelled")
    reused_from: str | None = Field(None, description="the job whose stored result this one reuses")
    links: dict[str, str]


class JobPage(BaseModel):
    jobs: list[JobView]
    next_cursor: str | None = Field(None, description="pass as cursor for the next page; null at the end")


class JobResult(BaseModel):
    """The body of the synchronous endpoint of the job's kind (e.g. POST /v1/captures), byte for byte."""

    model_config = ConfigDict(extra="allow")


def _doc(model: type, description: str, media: tuple[str, ...] = ()) -> dict:
    ok: dict[str, Any] = {"model": model, "description": description}
    if media:
        ok["content"] = {m: {} for m in media}
    return {200: ok, **_ERRORS}


def service(request: Request) -> JobService:
    """The app's job service (started on first use)."""
    return request.app.state.jobs()


def _job_response(view: dict, status: int) -> Response:
    headers = {"Location": view["links"]["self"]}
    return json_response(json_bytes(view, ascii_only=False), headers, status_code=status)


@router.post(
    "/jobs",
    status_code=202,
    responses={**_doc(JobView, "an earlier job with this Idempotency-Key"), 202: {"model": JobView}},
    summary="Submit a job (or a sweep)",
)
def submit(
    request: Request,
    body: JobSubmission = Body(...),
    idempotency_key: str | None = Header(None, alias="Idempotency-Key", max_length=200),
) -> Response:
    """Validate and cost-check the request as its synchronous endpoint does, then queue it: 202 with the job
    and ``Location``.  A repeated ``Idempotency-Key`` returns the job it created (200)."""
    view, created = service(request).submit(body.model_dump(exclude_none=True), idempotency_key)
    return _job_response(view, 202 if created else 200)


@router.get("/jobs", responses=_doc(JobPage, "a page of jobs"), summary="List jobs")
def list_jobs(
    request: Request,
    state: Literal["queued", "running", "succeeded", "failed", "cancelled"] | None = Query(None),
    limit: int = Query(50, ge=1, le=1000, description="jobs per page"),
    cursor: str | None = Query(None, description="next_cursor of the previous page"),
) -> Response:
    """Jobs in submission order, a page at a time (``next_cursor`` continues; null at the end)."""
    return json_response(json_bytes(service(request).list(state, limit, cursor), ascii_only=False))


@router.get(
    "/jobs/{job_id}", responses=_doc(JobView, "the job"), summary="A job: state, progress, plan, timings, error"
)
def get_job(job_id: str, request: Request) -> Response:
    return json_response(json_bytes(service(request).view(job_id), ascii_only=False))


@router.get(
    "/jobs/{job_id}/result",
    responses={
        **_doc(JobResult, "the result as JSON, OpenEXR or PNG", ("image/x-exr", "image/png")),
        409: {**error_responses()[422], "description": "the job has not succeeded (yet)"},
        410: {**error_responses()[422], "description": "the stored result was lost or evicted"},
    },
    summary="A finished job's result",
)
def get_result(
    job_id: str, request: Request, format: Literal["json", "exr", "png"] = Query("json", description="json, exr or png")
) -> Response:
    """The same bytes the synchronous endpoint returns for the same request; 409 while the job is not
    finished, 410 if its stored result was lost (failed its hash) or evicted."""
    data, kind = service(request).result(job_id, format)
    return media_response(data, format, inline(f"{kind}.{format}") if format != "json" else None)


@router.delete(
    "/jobs/{job_id}",
    status_code=202,
    responses={**_doc(JobView, "the job, being cancelled (sent as 202)"), 204: {"description": "deleted"}},
    summary="Cancel a job, or delete a finished one",
)
def delete_job(job_id: str, request: Request) -> Response:
    """A queued or running job is cancelled (202: work stops within a tile's time); a finished one is deleted
    with its result (204)."""
    view = service(request).cancel_or_delete(job_id)
    if view is None:
        return Response(status_code=204)
    return _job_response(view, 202)


@router.get(
    "/jobs/{job_id}/events",
    responses=_doc(
        JobView, "text/event-stream: `event: job` with the job as data, then `event: end`", ("text/event-stream",)
    ),
    summary="Server-sent events of a job's progress",
)
async def job_events(job_id: str, request: Request) -> Response:
    """``event: job`` with the job (as GET /v1/jobs/{id}) whenever it changes, every 0.25 s at most, then
    ``event: end`` once it is finished."""
    jobs = service(request)
    jobs.record(job_id)  # 404 before the stream starts

    async def stream():
        last = b""
        while True:
            try:
                view = jobs.view(job_id)
            except JobNotFound:
                yield b'event: end\ndata: {"deleted": true}\n\n'
                return
            data = json_bytes(view)
            if data != last:
                last = data
                yield b"event: job\ndata: " + data + b"\n\n"
            if view["state"] in _TERMINAL:
                yield b"event: end\ndata: {}\n\n"
                return
            if await request.is_disconnected():
                return
            await asyncio.sleep(0.25)

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})
