"""Property-based contract test of the whole HTTP API with Schemathesis.

The real service runs as a child process (uvicorn, ``python -m service serve``); ``schemathesis run`` generates
requests from ``GET /openapi.json`` for every operation (examples, coverage, fuzzing and stateful phases, all
checks, fixed seed, bounded time) and its JSON report must show at least 2000 test cases and no failure of any
check: no server error, every response's status, content type, headers and body as the schema documents them,
schema-invalid requests refused, 405 with an Allow header that names the path's methods.  Schema-valid requests
refused with 413 (cost limits) or 422 (constraints JSON Schema cannot state) count as documented answers
(tests/schemathesis.toml).  The service runs with reduced cost limits so that every generated request finishes
in seconds; the contract does not depend on the limits' values.

A longer run: docs/api.md ("Contract testing").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from service_process import ROOT, serve

pytestmark = pytest.mark.slow

#: cost limits of the service under test (small, so that each generated request is quick)
SMALL_LIMITS = {
    "SENSORIUM_MAX_SAMPLES": str(1 << 20),
    "SENSORIUM_MAX_PHOTOSITES": str(1 << 16),
    "SENSORIUM_MAX_DISPLAY_PIXELS": str(1 << 16),
    "SENSORIUM_MAX_PATTERN_POINTS": str(1 << 16),
    "SENSORIUM_MAX_PATTERN_WORK": str(1 << 18),
    "SENSORIUM_MAX_CONES": "20000",
    "SENSORIUM_MAX_ANALYSIS_PIXELS": str(1 << 18),
    "SENSORIUM_MAX_SPECTRUM_TERMS": str(1 << 24),
    "SENSORIUM_MAX_SCENE_IMAGE_VALUES": str(1 << 18),
    # requests wait for a simulation slot instead of a 503 (a documented answer, but a 5xx to Schemathesis)
    "SENSORIUM_SLOT_WAIT_S": "600",
}
SEED = 16
MAX_EXAMPLES = int(os.environ.get("SENSORIUM_SCHEMATHESIS_EXAMPLES", "10"))
MAX_TIME_S = int(os.environ.get("SENSORIUM_SCHEMATHESIS_MAX_TIME_S", "600"))


def run_schemathesis(url: str, report: Path, max_examples: int, max_time_s: int) -> dict:
    exe = Path(sys.executable).with_name("schemathesis")
    cmd = [
        str(exe),
        "--config-file",
        str(ROOT / "tests" / "schemathesis.toml"),
        "run",
        url + "/openapi.json",
        "--checks",
        "all",
        # DELETE of a queued or running job cancels it and keeps its record (tests/schemathesis.toml says why);
        # "--checks all" would turn the check back on over the config file's "enabled = false"
        "--exclude-checks",
        "use_after_free",
        "--max-examples",
        str(max_examples),
        "--seed",
        str(SEED),
        "--max-time",
        str(max_time_s),
        # one worker: Hypothesis describes filter lambdas with ast.parse, which is not thread-safe on CPython
        # 3.11 ("SystemError: AST constructor recursion depth mismatch", python/cpython#106905)
        "--workers",
        "1",
        "--request-timeout",
        "600",
        "--generation-database",
        "none",
        "--continue-on-failure",
        "--no-color",
        "--report",
        "json",
        "--report-json-path",
        str(report),
    ]
    # run in the report's directory: Schemathesis keeps a .schemathesis/ cache in its working directory
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=max_time_s + 300, cwd=report.parent)
    (report.parent / "schemathesis.txt").write_text(out.stdout + out.stderr)
    assert report.exists(), out.stdout[-3000:] + out.stderr[-3000:]
    return json.loads(report.read_text())


def test_schemathesis_finds_no_failure(tmp_path):
    env = {**SMALL_LIMITS, "SENSORIUM_DATA_DIR": str(tmp_path / "data")}
    with serve(tmp_path, env) as (url, proc):
        result = run_schemathesis(url, tmp_path / "report.json", MAX_EXAMPLES, MAX_TIME_S)
        assert proc.poll() is None, "the service died during the run"
    text = (tmp_path / "schemathesis.txt").read_text()
    assert result["operations"]["tested"] == result["operations"]["total"] >= 16, result["operations"]
    assert result["test_cases"]["generated"] >= 2000, result["test_cases"]
    failures = {f["code"]: (f["title"], f["count"], f["operations"]) for f in result["failures"]}
    assert "ST101" not in failures, failures.get("ST101")  # server errors
    assert not failures, f"{failures}\n{text[-6000:]}"
    # Hypothesis' "inconsistent results" (a case that failed once and passed when replayed, e.g. under load) is
    # reported as a Runtime Error without a failed check; any other error fails the test
    errors = [e for e in result["errors"] if not (e["title"] == "Runtime Error" and "Inconsistent results" in text)]
    assert not errors, f"{errors}\n{text[-6000:]}"
