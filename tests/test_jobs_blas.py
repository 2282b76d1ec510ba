"""The cone mosaic's bytes do not depend on the BLAS thread count (docs/conventions.md: the same bytes on any
number of threads): the mosaic's periodogram is a complex matrix product, which a multi-threaded BLAS may sum
in a different order.  Each run is a fresh interpreter with its BLAS thread count set by the environment, as
a Dask worker started with OMP_NUM_THREADS=1 (Dask's default) or a service with the machine's threads would be."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import hashlib, sys
from service.app.retina import mosaic
from threadpoolctl import threadpool_info
r = mosaic({"field_deg": [0.4, 0.4], "center_ecc_deg": [2, 0], "seed": 3}, output_format="json")
threads = max([i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"] or [1])
print(threads, hashlib.sha256(r.to_json()).hexdigest())
"""


def _run(threads: int) -> tuple[int, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env[name] = str(threads)
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300, check=True
    ).stdout.split()
    return int(out[-2]), out[-1]


def test_mosaic_bytes_do_not_depend_on_the_blas_thread_count():
    one, two = _run(1), _run(2)
    assert one[0] == 1 and two[0] == 2, (one, two)  # the environment did set the BLAS pools
    assert one[1] == two[1]
    assert len(hashlib.sha256(b"").hexdigest()) == len(one[1])
