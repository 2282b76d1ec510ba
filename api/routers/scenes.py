"""GET /v1/scenes (the scene kinds, built-in 3-D scenes), POST/GET /v1/assets (files 3-D scenes may name)."""

from __future__ import annotations

import json
import time
import typing
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import Response

from service.app.requests import SceneSpec
from service.engine.errors import LimitError
from service.scenes3d import assets, limits
from service.scenes3d.builtin_scenes import BUILTINS, builtin_entry
from service.scenes3d.plugins import PLUGINS
from service.scenes3d.renderer import batch_rays, renderer, scalar_max_rays

from ..schemas import ErrorResponse

router = APIRouter(prefix="/v1")

_ERRORS = {
    404: {"model": ErrorResponse, "description": "no such scene or asset"},
    413: {"model": ErrorResponse, "description": "asset too large for the configured limits"},
    422: {"model": ErrorResponse, "description": "invalid request; `field` names what is wrong"},
    500: {"model": ErrorResponse, "description": "internal error (logged; no traceback)"},
}


def _json(obj, started: float, status: int = 200) -> Response:
    body = json.dumps(obj, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode("utf-8")
    return Response(
        content=body,
        media_type="application/json",
        status_code=status,
        headers={"X-Sensorium-Timing-s": f"{time.perf_counter() - started:.6f}"},
    )


def _scene_kinds() -> list[str]:
    return sorted(
        k
        for m in typing.get_args(typing.get_args(SceneSpec)[0])
        for k in typing.get_args(m.model_fields["kind"].annotation)
    )


@router.get("/scenes", responses=_ERRORS, summary="Scene kinds and the built-in 3-D scenes")
def list_scenes() -> Response:
    """Every scene `kind`, and for 3-D scenes (`kind: "mitsuba"`): the built-in scenes (description,
    default camera, the field of view they are framed for, their scene dictionary), the plugin types a
    scene may use, the asset rules and size limits, and which Mitsuba variant serves them."""
    t0 = time.perf_counter()
    r = renderer()
    return _json(
        {
            "kinds": _scene_kinds(),
            "mitsuba": {
                "builtin": [builtin_entry(n) for n in BUILTINS],
                "builtin_assets": {f"builtin:{n}": d for n, (_, d, _) in assets.BUILTIN_ASSETS.items()},
                "plugins": {c: sorted(t) for c, t in PLUGINS.items()},
                "files": 'a \'filename\' must be "asset:<id>" (POST /v1/assets) or "builtin:<name>"; any other '
                "file name, path, URL or <include> is refused",
                "limits": {
                    "depth": limits.MAX_DEPTH,
                    "nodes": limits.MAX_NODES,
                    "list_length": limits.MAX_LIST,
                    "string_length": limits.MAX_STRING,
                    "xml_bytes": limits.MAX_XML_BYTES,
                    "max_depth": limits.MAX_PATH_DEPTH,
                    "asset_bytes": assets.max_asset_bytes(),
                    "scalar_fallback_rays": scalar_max_rays(),
                },
                "renderer": {
                    "variant": r.variant,
                    "reason": r.reason,
                    "version": r.version,
                    "batch_rays": batch_rays(),
                },
            },
        },
        t0,
    )


@router.get("/scenes/{name}", responses=_ERRORS, summary="One built-in 3-D scene")
def get_scene(name: str) -> Response:
    """A built-in 3-D scene with its scene dictionary (copy it into `scene.scene_dict` to modify it)."""
    t0 = time.perf_counter()
    if name not in BUILTINS:
        raise HTTPException(status_code=404, detail=f"no built-in scene {name!r}; known: {', '.join(BUILTINS)}")
    return _json(builtin_entry(name), t0)


@router.post("/assets", status_code=201, responses=_ERRORS, summary="Upload a file a 3-D scene may reference")
async def upload_asset(
    request: Request,
    format: Literal["png", "jpeg", "exr", "obj", "ply", "spd"] | None = Query(
        None,
        description="png, jpeg, exr (textures, environment maps), obj, ply (meshes), "
        "spd (spectrum: 'wavelength_nm value' lines); binary formats are "
        "recognised from their content",
    ),
) -> Response:
    """The raw request body is the file.  It is checked (format by content, size, image pixels, mesh
    elements) and stored under the service's asset directory by the SHA-256 of its content; the returned
    `id` ("asset:<sha256>") is what a scene's `filename` names."""
    t0 = time.perf_counter()
    limit = assets.max_asset_bytes()
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise LimitError("body", f"the asset exceeds {limit} bytes")
        chunks.append(chunk)
    info = assets.store(b"".join(chunks), format)
    return _json(info.to_dict(), t0, status=201)


@router.get("/assets", responses=_ERRORS, summary="The uploaded assets")
def list_assets() -> Response:
    t0 = time.perf_counter()
    return _json(
        {
            "assets": [a.to_dict() for a in assets.list_assets()],
            "builtin": {f"builtin:{n}": d for n, (_, d, _) in assets.BUILTIN_ASSETS.items()},
        },
        t0,
    )


@router.get("/assets/{asset_id}", responses=_ERRORS, summary="One uploaded asset's metadata")
def get_asset(asset_id: str) -> Response:
    t0 = time.perf_counter()
    a = assets.info(asset_id if asset_id.startswith("asset:") else "asset:" + asset_id)
    if a is None:
        raise HTTPException(status_code=404, detail=f"no asset {asset_id[:80]!r}")
    return _json(a.to_dict(), t0)
