"""The real service as a child process for tests: ``python -m service serve`` (uvicorn) on a free port, with its own
asset directory and environment, optionally under an address-space cap (``resource.RLIMIT_AS``)."""

from __future__ import annotations

import contextlib
import os
import resource
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def peak_rss_bytes(pid: int) -> int:
    """High-water mark of the resident set of process ``pid`` (VmHWM), bytes."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    return 0


def peak_address_space_bytes(pid: int) -> int:
    """High-water mark of the address space of process ``pid`` (VmPeak), bytes."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmPeak:"):
            return int(line.split()[1]) * 1024
    return 0


@contextlib.contextmanager
def serve(
    tmp: Path, env: dict[str, str] | None = None, address_space_bytes: int | None = None, timeout_s: float = 90.0
) -> Iterator[tuple[str, subprocess.Popen]]:
    """Start the service; yields (base URL, process).  Its output goes to ``tmp/server.log``."""
    port = free_port()
    full_env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "SENSORIUM_PORT": str(port),
        "SENSORIUM_ASSET_DIR": str(tmp / "assets"),
        **(env or {}),
    }

    def cap() -> None:
        if address_space_bytes is not None:
            resource.setrlimit(resource.RLIMIT_AS, (address_space_bytes, address_space_bytes))

    log = open(tmp / "server.log", "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [sys.executable, "-m", "service", "serve"],
        cwd=ROOT,
        env=full_env,
        stdout=log,
        stderr=subprocess.STDOUT,
        preexec_fn=cap,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout_s
        while True:
            if proc.poll() is not None:
                raise RuntimeError(
                    f"the service exited ({proc.returncode}): {(tmp / 'server.log').read_text()[-2000:]}"
                )
            try:
                if httpx.get(url + "/v1/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("the service did not start")
            time.sleep(0.2)
        yield url, proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()
