"""The architecture holds: the layers import one way (import-linter's contracts in pyproject.toml), the tree
is lint-clean and formatted (ruff), and every route follows the router convention of ``api/routers``:
no ``response_model``, the documented 200 schema in ``responses=``, and JSON that validates against it."""

from __future__ import annotations

import importlib
import pkgutil
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fastapi.routing import APIRoute
from pydantic import BaseModel

import api.routers

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def _tool(name: str) -> str | None:
    """The console script ``name`` of this interpreter's environment, else one on PATH."""
    here = BIN / name
    return str(here) if here.exists() else shutil.which(name)


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


# ---------------------------------------------------------------- layers
def test_import_contracts_are_kept():
    exe = _tool("lint-imports")
    assert exe is not None, "lint-imports (import-linter) is missing: install the test extra (pip install -e '.[test]')"
    r = _run(exe, "--no-cache")
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "0 broken" in out, out


# ---------------------------------------------------------------- lint and format
def test_ruff_check_passes():
    exe = _tool("ruff")
    assert exe is not None, "ruff is missing: install the test extra (pip install -e '.[test]')"
    r = _run(exe, "check", "--no-cache", "--output-format", "concise", ".")
    assert r.returncode == 0, r.stdout + r.stderr


def test_ruff_format_is_applied():
    exe = _tool("ruff")
    assert exe is not None, "ruff is missing: install the test extra (pip install -e '.[test]')"
    r = _run(exe, "format", "--check", "--no-cache", ".")
    out = r.stdout + r.stderr
    files = [ln.strip() for ln in out.splitlines() if "-->" in ln or ln.startswith("Would reformat")]
    assert r.returncode == 0, "run ruff format on:\n" + "\n".join(files or [out[-4000:]])


# ---------------------------------------------------------------- the router convention
#: routes that document no 200 schema yet (the scenes and assets router)
UNDOCUMENTED = {"/v1/scenes", "/v1/scenes/{name}", "/v1/assets", "/v1/assets/{asset_id}"}


def _routes() -> list[APIRoute]:
    """The routes of every router module of ``api.routers``."""
    routes = []
    for info in pkgutil.iter_modules(api.routers.__path__):
        module = importlib.import_module(f"api.routers.{info.name}")
        routes += [r for r in module.router.routes if isinstance(r, APIRoute)]
    return routes


def test_the_routers_are_found():
    paths = {r.path for r in _routes()}
    assert {"/v1/health", "/v1/captures", "/v1/retina/mosaics", "/v1/filters/{name}"} <= paths, paths


def test_no_route_declares_a_response_model():
    offenders = [r.path for r in _routes() if r.response_model is not None]
    assert not offenders, f"routes return encoded bytes; document the schema in responses= instead: {offenders}"


def test_every_route_documents_its_200_schema():
    missing = [
        r.path
        for r in _routes()
        if r.include_in_schema
        and r.path not in UNDOCUMENTED
        and not isinstance(r.responses.get(200, {}).get("model"), type)
    ]
    assert not missing, missing


CHECKS = [
    ("get", "/v1/health", None),
    ("get", "/v1/sensors", None),
    ("get", "/v1/sensors/imx174", None),
    (
        "post",
        "/v1/sensors/characterize",
        {"sensor": {"preset": "imx174"}, "roi_rows": 24, "roi_columns": 24, "steps": 10},
    ),
    ("post", "/v1/retina/mosaics", {"field_deg": [0.1, 0.1], "seed": 1}),
    ("post", "/v1/sampling/patterns", {"sampler": "jittered", "grid": [6, 6], "seed": 1}),
    ("get", "/v1/filters", None),
    ("get", "/v1/filters/mitchell?points=21&frequencies=11", None),
    ("post", "/v1/analysis/aliasing", {"sample_grid": [8, 8], "output_grid": [16, 16]}),
]


@pytest.mark.parametrize(("method", "url", "body"), CHECKS, ids=[f"{m} {u.split('?')[0]}" for m, u, _ in CHECKS])
def test_json_responses_validate_against_the_documented_schema(client, method, url, body, assert_ok):
    path = url.split("?")[0]
    route = next(r for r in _routes() if method.upper() in r.methods and r.path_regex.match(path))
    model = route.responses[200]["model"]
    assert issubclass(model, BaseModel)
    resp = assert_ok(client.post(url, json=body) if method == "post" else client.get(url))
    model.model_validate(resp.json())
