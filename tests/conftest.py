"""Shared fixtures for the HTTP contract tests (tests/test_api_contract.py, tests/test_api_errors.py).

Everything runs against the real application built by ``api.app.create_app`` through
``fastapi.testclient.TestClient``; nothing is mocked.
"""

from __future__ import annotations

import copy
import json

import pytest
from fastapi.testclient import TestClient
from jobs_support import dask_cluster, make_jobs_app  # noqa: F401  (the job tests' fixtures: one cluster per session)

from api.app import create_app
from service.engine.limits import Limits

# Small, fast request bodies (deep-copied by the fixtures so tests may mutate them).
CAPTURE_BODY = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 12, "columns": 20, "pitch_m": 5e-6, "fill_factor": 1.0},
    "exposure_s": 0.01,
    "sampling": {"sampler": "sobol", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}

DISPLAY_BODY = {
    "image": {"values": [[0, 128], [255, 64]], "dtype": "uint8", "encoding": "srgb"},
    "display": {"kind": "sample_and_hold", "pitch_m": 2.5e-4, "fill_factor": 1.0, "peak_luminance_cd_m2": 100},
    "oversampling": 4,
}


@pytest.fixture(scope="session")
def make_client():
    """Factory: a TestClient on a fresh app; 500s come back as responses, not raised exceptions."""

    def make(limits: Limits | None = None, **app_kwargs) -> TestClient:
        app = create_app(limits=limits if limits is not None else Limits(), **app_kwargs)
        return TestClient(app, raise_server_exceptions=False)

    return make


@pytest.fixture(scope="session")
def client(make_client) -> TestClient:
    """A client on an app with the default (built-in, not environment) limits."""
    return make_client()


@pytest.fixture
def capture_body():
    """Factory for a capture request body; keyword arguments replace top-level keys."""

    def make(**overrides) -> dict:
        body = copy.deepcopy(CAPTURE_BODY)
        body.update(copy.deepcopy(overrides))
        return body

    return make


@pytest.fixture
def display_body():
    """Factory for a display request body; keyword arguments replace top-level keys."""

    def make(**overrides) -> dict:
        body = copy.deepcopy(DISPLAY_BODY)
        body.update(copy.deepcopy(overrides))
        return body

    return make


def _check_no_traceback(resp) -> None:
    text = resp.content.decode("utf-8", errors="replace")
    assert "Traceback" not in text, f"response body leaks a traceback: {text[:500]}"
    assert 'File "' not in text, f"response body leaks a stack frame: {text[:500]}"


@pytest.fixture(scope="session")
def assert_problem():
    """Check a problem response: status, JSON body {"error", "detail": [{"field", "message"}]}, named field.

    ``field`` is the exact dotted field expected among the detail items.  Returns the body.
    """

    def check(resp, status: int, field: str | None) -> dict:
        _check_no_traceback(resp)
        assert resp.status_code == status, f"expected {status}, got {resp.status_code}: {resp.text[:500]}"
        assert resp.headers["content-type"].startswith("application/json"), resp.headers["content-type"]
        body = resp.json()
        assert {"error", "detail"} <= set(body) <= {"error", "detail", "omitted"}, body
        assert isinstance(body["error"], str) and body["error"], body
        assert isinstance(body["detail"], list) and body["detail"], body
        for item in body["detail"]:
            assert set(item) == {"field", "message"}, item
            assert isinstance(item["field"], str) and item["field"], item
            assert isinstance(item["message"], str) and item["message"], item
        if field is not None:
            fields = [item["field"] for item in body["detail"]]
            assert field in fields, f"expected field {field!r}, got {fields}"
        if status == 413:
            assert body["error"] == "too_large", body
        elif 400 <= status < 500:
            assert body["error"] in ("invalid_request", "http_error"), body
        return body

    return check


@pytest.fixture(scope="session")
def assert_ok():
    """Check a 200 response of the given media type (no traceback) and return it."""

    def check(resp, media: str = "application/json"):
        if media == "application/json":
            _check_no_traceback(resp)
        assert resp.status_code == 200, f"expected 200, got {resp.status_code}: {resp.text[:500]}"
        assert resp.headers["content-type"].startswith(media), resp.headers["content-type"]
        return resp

    return check


def raw_json(body: dict, replace: dict[str, str]) -> bytes:
    """JSON bytes of ``body`` with literal substrings replaced (to inject NaN / Infinity tokens)."""
    text = json.dumps(body)
    for old, new in replace.items():
        assert old in text, (old, text)
        text = text.replace(old, new)
    return text.encode()


@pytest.fixture(scope="session")
def raw():
    return raw_json
