"""docker-compose.yml agrees with the image and the service: the same image in every role, roles the
entrypoint knows, the workers on the scheduler's port, settings the service reads, the data volume where the
image keeps its data (static checks, in the default suite; the image itself runs in test_image.py)."""

import re
import shlex
from pathlib import Path

import yaml

from service.app.settings import Settings

ROOT = Path(__file__).resolve().parents[2]


def _compose():
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def _dockerfile_env():
    text = (ROOT / "Dockerfile").read_text().replace("\\\n", " ")
    env = {}
    for line in text.splitlines():
        if line.strip().upper().startswith("ENV "):
            env.update(kv.split("=", 1) for kv in shlex.split(line.strip()[4:]) if "=" in kv)
    return env


def _entrypoint_roles():
    text = (ROOT / "docker" / "entrypoint.sh").read_text()
    case = text[text.index('case "$role" in') :]
    return {r.strip() for arm in re.findall(r"^    ([a-z| ]+)\)$", case, flags=re.M) for r in arm.split("|")}


def test_compose_runs_api_scheduler_and_two_workers_from_one_image():
    services = _compose()["services"]
    assert set(services) == {"api", "scheduler", "worker-1", "worker-2"}
    images = {s["image"] for s in services.values()}
    assert len(images) == 1, images
    assert sum("build" in s for s in services.values()) == 1, "one service builds the image the others use"
    roles = {name: s["command"][0] for name, s in services.items()}
    assert roles == {"api": "api", "scheduler": "scheduler", "worker-1": "worker", "worker-2": "worker"}
    assert set(roles.values()) <= _entrypoint_roles()
    for name in ("worker-1", "worker-2"):
        assert services[name]["command"][1] == "tcp://scheduler:8786"  # the scheduler role's default port
        assert services[name]["depends_on"]["scheduler"]["condition"] == "service_healthy"
    assert services["api"]["depends_on"]["scheduler"]["condition"] == "service_healthy"
    assert "HEALTHCHECK" in (ROOT / "Dockerfile").read_text()


def test_compose_api_settings_are_the_services_and_its_volume_is_the_data_dir():
    api = _compose()["services"]["api"]
    fields = {f"SENSORIUM_{name.upper()}" for name in Settings.model_fields}
    for name in api["environment"]:
        assert name in fields, f"docker-compose.yml sets {name}, which the service does not read"
    assert api["environment"]["SENSORIUM_DASK_SCHEDULER"] == "tcp://scheduler:8786"
    data_dir = api["environment"].get("SENSORIUM_DATA_DIR", _dockerfile_env()["SENSORIUM_DATA_DIR"])
    assert data_dir == _dockerfile_env()["SENSORIUM_DATA_DIR"] == "/data"
    volumes = dict(v.split(":", 1) for v in api["volumes"])
    assert volumes.get("sensorium-data") == data_dir, "the database and results must live on the named volume"
    assert "sensorium-data" in _compose()["volumes"]
    port = _dockerfile_env()["SENSORIUM_PORT"]
    assert any(p.endswith(f":{port}") for p in api["ports"])
