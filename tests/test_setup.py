"""Set-up consistency: README commands, .ci/run, Dockerfile and pyproject agree (no Docker engine here)."""

import re
import shlex
import tomllib
from pathlib import Path

from fastapi.testclient import TestClient

from service.app.settings import DEFAULT_HOST, DEFAULT_PORT

ROOT = Path(__file__).resolve().parent.parent


def _code_blocks(text):
    return [b.strip() for b in re.findall(r"```(?:bash|sh)?\n(.*?)```", text, flags=re.S)]


def test_readme_starts_with_serve_then_test_commands_and_ci_runs_the_test_command():
    blocks = _code_blocks((ROOT / "README.md").read_text())
    serve, test = blocks[0], blocks[1]
    assert "python -m service serve" in serve
    assert "pytest" in test
    ci = (ROOT / ".ci" / "run").read_text()
    assert test in ci.splitlines(), ".ci/run must run the README's test command verbatim"


def _dockerfile():
    lines = []
    for raw in (ROOT / "Dockerfile").read_text().replace("\\\n", " ").splitlines():
        raw = raw.strip()
        if raw and not raw.startswith("#"):
            lines.append(raw)
    return lines


def test_dockerfile_matches_pyproject_and_service():
    lines = _dockerfile()
    ins = {}
    for line in lines:
        word, _, rest = line.partition(" ")
        ins.setdefault(word.upper(), []).append(rest.strip())
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    # base image satisfies requires-python
    assert ins["FROM"][0].startswith("python:3.11")
    assert pyproject["project"]["requires-python"] == ">=3.11"
    # every package pyproject installs is copied, and exists
    copied = {shlex.split(c)[0] for c in ins["COPY"]}
    for pattern in pyproject["tool"]["setuptools"]["packages"]["find"]["include"]:
        pkg = pattern.rstrip("*")
        assert pkg in copied, f"Dockerfile does not COPY {pkg}"
        assert (ROOT / pkg / "__init__.py").exists()
    assert "pyproject.toml" in ins["COPY"][0]
    assert any("pip install ." in r for r in ins["RUN"])
    # non-root user
    assert ins["USER"][-1] not in ("root", "0")
    # the exposed port is the one the CMD serves and the health check probes
    port = int(ins["EXPOSE"][0])
    cmd = " ".join(ins["CMD"])
    assert "service" in cmd and "serve" in cmd and f'"{port}"' in cmd
    assert f"127.0.0.1:{port}/v1/health" in ins["HEALTHCHECK"][0]
    assert port == DEFAULT_PORT and DEFAULT_HOST == "127.0.0.1"
    assert (ROOT / "service" / "__main__.py").exists()


def test_health_route_the_healthcheck_uses_exists():
    from api.app import create_app

    assert TestClient(create_app()).get("/v1/health").status_code == 200


def test_physics_packages_do_not_import_the_web_framework():
    for pkg in ("service", "sensor_models", "display_models"):
        for path in (ROOT / pkg).rglob("*.py"):
            text = path.read_text()
            assert not re.search(r"^\s*(from|import)\s+(fastapi|starlette)", text, flags=re.M), path
