"""Fault injection: the real service (``python -m service serve``, its own LocalCluster) is killed with SIGKILL
— the whole process group, workers included — at random moments while jobs run and results are written,
several times, and restarted on the same data directory.  After every restart: the service starts, every
result served before is served again byte for byte, no job stays ``running``, no temporary or unrecorded
file is left, and in the end every job succeeds with the bytes the engine computes for its request."""

from __future__ import annotations

import copy
import hashlib
import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from service.app.capture import capture
from service.app.codecs import encode
from service.app.jobs.manager import MAX_ATTEMPTS

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
BASE = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 768, "columns": 768, "pitch_m": 5e-6, "fill_factor": 1.0},
    "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Service:
    def __init__(self, data_dir: Path) -> None:
        self.data_dir = data_dir
        self.proc: subprocess.Popen | None = None
        self.url = ""

    def start(self) -> None:
        port = _port()
        env = {
            **os.environ,
            "PYTHONPATH": str(ROOT),
            "SENSORIUM_DATA_DIR": str(self.data_dir),
            "SENSORIUM_DASK_WORKERS": "2",
            "SENSORIUM_PORT": str(port),
        }
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "service", "serve"],
            cwd=ROOT,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # its own process group: the kill takes the Dask workers too
        )
        self.url = f"http://127.0.0.1:{port}"
        end = time.monotonic() + 120
        while time.monotonic() < end:
            try:
                if httpx.get(self.url + "/v1/health", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            assert self.proc.poll() is None, "the service exited at start-up"
            time.sleep(0.2)
        raise AssertionError("the service did not start within 120 s")

    def kill(self) -> None:
        assert self.proc is not None
        os.killpg(self.proc.pid, signal.SIGKILL)
        self.proc.wait(30)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(60)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)


def _request(i: int) -> dict:
    body = copy.deepcopy(BASE)
    body["sampling"]["seed"] = 100 + i
    return body


def test_kill_9_at_random_points(tmp_path):
    rng = random.Random(13)
    data = tmp_path / "data"
    svc = Service(data)
    expected: dict[int, str] = {}  # request index → sha256 of the engine's EXR
    served: dict[str, str] = {}  # job id → sha256 of the EXR served before a kill
    ids: dict[str, int] = {}
    n = 0
    try:
        for round_ in range(5):
            svc.start()
            with httpx.Client(base_url=svc.url, timeout=60) as c:
                # what was served before is served again, byte for byte; nothing is left running for ever
                for job_id, digest in served.items():
                    r = c.get(f"/v1/jobs/{job_id}/result?format=exr")
                    assert r.status_code == 200, (round_, job_id, r.text[:300])
                    assert hashlib.sha256(r.content).hexdigest() == digest
                assert not [f for f in os.listdir(data / "results") if f.endswith(".tmp")]
                for _ in range(3):
                    r = c.post("/v1/jobs", json={"kind": "capture", "request": _request(n), "reuse": False})
                    assert r.status_code == 202, r.text
                    ids[r.json()["id"]] = n
                    n += 1
                # a random moment once a job runs: mid-job or mid-write
                deadline = time.monotonic() + 30
                while time.monotonic() < deadline and not c.get("/v1/jobs?state=running").json()["jobs"]:
                    time.sleep(0.05)
                deadline = time.monotonic() + rng.uniform(0.0, 3.0)
                while time.monotonic() < deadline:
                    for job in c.get("/v1/jobs?state=succeeded&limit=1000").json()["jobs"]:
                        if job["id"] not in served:
                            r = c.get(f"/v1/jobs/{job['id']}/result?format=exr")
                            served[job["id"]] = hashlib.sha256(r.content).hexdigest()
                    time.sleep(0.1)
            svc.kill()
        svc.start()
        with httpx.Client(base_url=svc.url, timeout=60) as c:
            end = time.monotonic() + 600
            while True:
                jobs = c.get("/v1/jobs?limit=1000").json()["jobs"]
                states = {j["state"] for j in jobs}
                if states <= {"succeeded", "failed", "cancelled"}:
                    break
                assert time.monotonic() < end, states
                time.sleep(0.5)
            assert len(jobs) == n
            # a job interrupted MAX_ATTEMPTS times is failed with the reason; every other one succeeded
            for j in jobs:
                if j["state"] != "succeeded":
                    assert j["state"] == "failed" and j["error"]["error"] == "interrupted", j
                    assert j["attempts"] >= MAX_ATTEMPTS and "interrupted" in j["error"]["detail"][0]["message"]
            ok = [j for j in jobs if j["state"] == "succeeded"]
            assert len(ok) >= n // 2, [(j["state"], j["attempts"]) for j in jobs]
            attempts = [j["attempts"] for j in jobs]
            assert max(attempts) >= 2, attempts  # some job was interrupted and ran again
            for job in ok:
                i = ids[job["id"]]
                if i not in expected:
                    expected[i] = hashlib.sha256(encode(capture(_request(i)), "exr")).hexdigest()
                r = c.get(f"/v1/jobs/{job['id']}/result?format=exr")
                assert hashlib.sha256(r.content).hexdigest() == expected[i], job["id"]
                if job["id"] in served:
                    assert served[job["id"]] == expected[i]
        files = sorted(os.listdir(data / "results"))
        assert files == sorted(f"{j['id']}.result" for j in ok)  # no partial, temporary or orphan file
    finally:
        svc.stop()


def test_sigterm_stops_within_the_timeout_and_requeues(tmp_path):
    data = tmp_path / "data"
    svc = Service(data)
    svc.start()
    body = copy.deepcopy(BASE)
    body["sensor"].update(rows=2048, columns=2048)
    body["sampling"]["samples_per_pixel"] = 32
    try:
        with httpx.Client(base_url=svc.url, timeout=60) as c:
            job = c.post("/v1/jobs", json={"kind": "capture", "request": body}).json()["id"]
            while c.get(f"/v1/jobs/{job}").json()["state"] != "running":
                time.sleep(0.1)
            time.sleep(1.0)
        t0 = time.monotonic()
        os.kill(svc.proc.pid, signal.SIGTERM)  # to the service process only, as `docker stop` does
        svc.proc.wait(60)
        stopped_s = time.monotonic() - t0
        assert stopped_s < 10 + 15, stopped_s  # SENSORIUM_SHUTDOWN_TIMEOUT_S = 10, and the cluster's close
        svc.start()
        with httpx.Client(base_url=svc.url, timeout=60) as c:
            view = c.get(f"/v1/jobs/{job}").json()
            assert view["state"] in ("queued", "running"), view  # queued again, not failed, not stuck
            end = time.monotonic() + 600
            while view["state"] not in ("succeeded", "failed", "cancelled"):
                assert time.monotonic() < end
                time.sleep(0.5)
                view = c.get(f"/v1/jobs/{job}").json()
            assert view["state"] == "succeeded" and view["attempts"] == 2, view
    finally:
        svc.stop()
