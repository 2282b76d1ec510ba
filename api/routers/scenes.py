"""GET /v1/scenes (the scene kinds, built-in 3-D scenes), POST/GET /v1/assets (files 3-D scenes may name)."""

from __future__ import annotations

import os
import time
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from service.app import scenes
from service.app.codecs import json_bytes

from ..responses import error_responses, json_response, since, timing

router = APIRouter(prefix="/v1")

_ERRORS = error_responses(not_found="no such scene or asset", too_large="asset too large for the configured limits")


def _json(obj: dict, started: float, status: int = 200) -> Response:
    return json_response(json_bytes(obj, ascii_only=False), timing(since(started)), status)


@router.get("/scenes", responses=_ERRORS, summary="Scene kinds and the built-in 3-D scenes")
def list_scenes() -> Response:
    """Every scene `kind`, and for 3-D scenes (`kind: "mitsuba"`): the built-in scenes (description,
    default camera, the field of view they are framed for, their scene dictionary), the plugin types a
    scene may use, the asset rules and size limits, and which Mitsuba variant serves them."""
    t0 = time.perf_counter()
    return _json(scenes.scene_list(), t0)


@router.get("/scenes/{name}", responses=_ERRORS, summary="One built-in 3-D scene")
def get_scene(name: str) -> Response:
    """A built-in 3-D scene with its scene dictionary (copy it into `scene.scene_dict` to modify it)."""
    t0 = time.perf_counter()
    try:
        return _json(scenes.scene_entry(name), t0)
    except scenes.UnknownSceneError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None


_UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "description": "the file itself (at most SENSORIUM_MAX_ASSET_BYTES bytes)",
        "content": {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}},
    }
}


@router.post(
    "/assets",
    status_code=201,
    responses=_ERRORS,
    summary="Upload a file a 3-D scene may reference",
    openapi_extra=_UPLOAD_BODY,
)
async def upload_asset(
    request: Request,
    format: Literal["png", "jpeg", "exr", "tiff", "npy", "npz", "obj", "ply", "spd"] | None = Query(
        None,
        description="png, jpeg, exr (textures, environment maps, image scenes), tiff, npy, npz (image scenes), "
        "obj, ply (meshes), "
        "spd (spectrum: 'wavelength_nm value' lines); binary formats are "
        "recognised from their content",
    ),
) -> Response:
    """The raw request body is the file.  It is checked (format by content, size, image pixels, mesh
    elements) and stored under the service's asset directory by the SHA-256 of its content; the returned
    `id` ("asset:<sha256>") is what a scene's `filename` names.

    The body streams into a part file in the service's asset directory; reading and checking it runs on a
    worker thread, so the event loop (and `/v1/health`) stays responsive during uploads."""
    t0 = time.perf_counter()
    part = scenes.upload_part_path()
    try:
        size = 0
        with open(part, "wb") as fh:
            async for chunk in request.stream():
                size += len(chunk)
                scenes.check_upload_size(size)
                if chunk:
                    await run_in_threadpool(fh.write, chunk)
        entry = await run_in_threadpool(scenes.commit_upload, part, format)
    finally:
        if os.path.exists(part):  # refused, or the client went away
            os.unlink(part)
    return _json(entry, t0, status=201)


@router.get("/assets", responses=_ERRORS, summary="The uploaded assets")
def list_assets() -> Response:
    t0 = time.perf_counter()
    return _json(scenes.asset_list(), t0)


@router.get("/assets/{asset_id}", responses=_ERRORS, summary="One uploaded asset's metadata")
def get_asset(asset_id: str) -> Response:
    t0 = time.perf_counter()
    try:
        return _json(scenes.asset_entry(asset_id), t0)
    except scenes.UnknownAssetError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None
