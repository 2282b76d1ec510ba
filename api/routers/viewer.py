"""GET /: the web viewer (static files of this package, no CDN, no build step); GET /docs and /redoc: Swagger UI
and ReDoc served from local files, so the API documentation works offline.

Assets: the viewer in ``api/static/viewer/``; Swagger UI from the ``swagger-ui-bundle`` package (its
``swagger_ui_path``, Apache-2.0); ReDoc's standalone bundle vendored in ``api/static/redoc/`` with its MIT
licence.  :func:`install` mounts them on an app (``app.mount`` is not carried by ``include_router``).
"""

from __future__ import annotations

from pathlib import Path

import swagger_ui_bundle
from fastapi import APIRouter, FastAPI
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles

__all__ = ["STATIC", "install", "router"]

STATIC = Path(__file__).resolve().parent.parent / "static"
SWAGGER = Path(swagger_ui_bundle.swagger_ui_path)

router = APIRouter(include_in_schema=False)


@router.get("/")
def viewer() -> FileResponse:
    """The viewer page."""
    return FileResponse(STATIC / "viewer" / "index.html", media_type="text/html")


@router.get("/docs")
def swagger_ui() -> HTMLResponse:
    return get_swagger_ui_html(
        openapi_url="/openapi.json",
        title="Sensorium — Swagger UI",
        swagger_js_url="/static/swagger/swagger-ui-bundle.js",
        swagger_css_url="/static/swagger/swagger-ui.css",
        swagger_favicon_url="/static/swagger/favicon-32x32.png",
        oauth2_redirect_url="/docs/oauth2-redirect",
    )


@router.get("/docs/oauth2-redirect")
def swagger_ui_redirect() -> HTMLResponse:
    return get_swagger_ui_oauth2_redirect_html()


@router.get("/redoc")
def redoc() -> HTMLResponse:
    return get_redoc_html(
        openapi_url="/openapi.json",
        title="Sensorium — ReDoc",
        redoc_js_url="/static/redoc/redoc.standalone.js",
        redoc_favicon_url="/static/swagger/favicon-32x32.png",
        with_google_fonts=False,
    )


def install(app: FastAPI) -> None:
    """Mount the static assets and include the viewer's routes on ``app`` (created with docs_url=None and
    redoc_url=None, so these routes serve /docs and /redoc)."""
    app.mount("/static/viewer", StaticFiles(directory=STATIC / "viewer"), name="viewer")
    app.mount("/static/redoc", StaticFiles(directory=STATIC / "redoc"), name="redoc")
    app.mount("/static/swagger", StaticFiles(directory=SWAGGER), name="swagger")
    app.include_router(router)
