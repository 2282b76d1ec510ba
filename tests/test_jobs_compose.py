"""docker-compose.yml against the Compose Specification's own JSON schema (no compose tool or daemon runs
here): ``tests/data/compose-spec.json`` is ``schema/compose-spec.json`` of https://github.com/compose-spec/
compose-spec (Apache-2.0) at commit 170098ba07d9f53c383a41bfd4c5166b0a4529a6 (2026-06-23), checked with the
``jsonschema`` package (Draft 7, as the schema declares).  The schema checks the file's shape (keys, types,
formats); what it cannot — services that name one another, the volume they mount — is checked below."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = json.loads((ROOT / "tests" / "data" / "compose-spec.json").read_text())


def _errors(doc: dict) -> list[str]:
    validator = jsonschema.Draft7Validator(SCHEMA)
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in validator.iter_errors(doc)]


def test_compose_file_follows_the_compose_specification():
    doc = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    assert _errors(doc) == []
    services = doc["services"]
    assert {"api", "scheduler", "worker-1", "worker-2"} <= set(services)
    for name, svc in services.items():
        for dep in svc.get("depends_on", {}):
            assert dep in services, f"{name} depends on an unknown service {dep}"
        for vol in svc.get("volumes", []):
            source = vol.split(":")[0] if isinstance(vol, str) else vol.get("source")
            assert source.startswith((".", "/")) or source in (doc.get("volumes") or {}), f"{name}: volume {source}"
    assert services["api"]["environment"]["SENSORIUM_DASK_SCHEDULER"] == "tcp://scheduler:8786"


@pytest.mark.parametrize(
    "break_it",
    [
        lambda d: d["services"]["api"].update(ports=[{"target": [8000]}]),
        lambda d: d["services"]["api"].update(restart_policy="always"),
        lambda d: d["services"]["api"]["depends_on"]["scheduler"].update(condition="when_ready"),
    ],
    ids=["port a list", "unknown key", "unknown depends_on condition"],
)
def test_the_schema_refuses_a_broken_file(break_it):
    """The check can fail: the schema refuses mistakes of the kinds a compose file makes."""
    doc = copy.deepcopy(yaml.safe_load((ROOT / "docker-compose.yml").read_text()))
    break_it(doc)
    assert _errors(doc)
