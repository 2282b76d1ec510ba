"""What the job tests share: one real Dask LocalCluster (worker processes) per test session, apps on a fresh
SQLite database each, and polling helpers."""

from __future__ import annotations

import copy
import time

import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from service.app.jobs import JobService
from service.app.settings import Settings
from service.engine.limits import Limits

TERMINAL = ("succeeded", "failed", "cancelled")

CAPTURE = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 64, "columns": 64, "pitch_m": 5e-6, "fill_factor": 1.0},
    "exposure_s": 0.01,
    "sampling": {"sampler": "sobol", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}

#: a capture that takes seconds (many tiles): for cancellation and the full queue
SLOW_CAPTURE = copy.deepcopy(CAPTURE)
SLOW_CAPTURE["sensor"].update(rows=2048, columns=2048)
SLOW_CAPTURE["sampling"].update(samples_per_pixel=32, sampler="jittered")

DISPLAY = {
    "image": {"values": [[0, 128], [255, 64]], "dtype": "uint8", "encoding": "srgb"},
    "display": {"kind": "sample_and_hold", "pitch_m": 2.5e-4, "fill_factor": 1.0, "peak_luminance_cd_m2": 100},
    "oversampling": 4,
}


def capture(**sensor) -> dict:
    body = copy.deepcopy(CAPTURE)
    body["sensor"].update(sensor)
    return body


@pytest.fixture(scope="session")
def dask_cluster():
    """A real LocalCluster of 2 worker processes (one thread each), shared by the session's job tests."""
    from service.app.jobs.cluster import local_cluster

    cluster = local_cluster(2)
    yield cluster
    cluster.close(timeout=10)


@pytest.fixture
def make_jobs_app(dask_cluster, tmp_path):
    """Factory: (TestClient, JobService) on a fresh data directory; settings fields as keyword arguments."""
    made: list[JobService] = []

    def make(limits: Limits | None = None, max_concurrent: int | None = None, **fields):
        fields.setdefault("data_dir", str(tmp_path / f"data{len(made)}"))
        fields.setdefault("dask_scheduler", dask_cluster.scheduler_address)
        settings = Settings(**fields)
        jobs = JobService(settings, limits or Limits())
        made.append(jobs)
        app = create_app(limits=limits or Limits(), settings=settings, job_service=jobs, max_concurrent=max_concurrent)
        return TestClient(app, raise_server_exceptions=False), jobs

    yield make
    for jobs in made:
        jobs.close(5)


def wait_for(client, job_id: str, states=TERMINAL, timeout_s: float = 120.0) -> dict:
    """Poll GET /v1/jobs/{id} until its state is one of ``states``."""
    end = time.monotonic() + timeout_s
    while True:
        view = client.get(f"/v1/jobs/{job_id}").json()
        if view.get("state") in states:
            return view
        if time.monotonic() > end:
            raise AssertionError(f"job {job_id} still {view.get('state')} after {timeout_s} s: {view}")
        time.sleep(0.05)


def without_timing(body: dict) -> dict:
    """A capture's JSON body without its wall times (which differ between any two runs)."""
    out = dict(body)
    out.pop("timing_s", None)
    out.pop("timings_s", None)
    return out
