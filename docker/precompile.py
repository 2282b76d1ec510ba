"""Compile the service's numba kernels while the image is built, into NUMBA_CACHE_DIR.

Without it, the first capture of every container — and of every Dask worker process — compiles the kernels of
service/engine/kernels*.py first (about 40 s on 2 busy cores).  Run as root in the Dockerfile; the cache
directory is then given to the service's user, so a kernel for a signature not seen here is cached there too.
Numba keys its cache on the source file and the CPU, so a machine with another CPU recompiles instead of using
a wrong kernel.
"""

import time

from service import capture
from service.engine.samplers import SAMPLER_NAMES

t0 = time.perf_counter()
for sampler in SAMPLER_NAMES:
    for scene in ({"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0}, {"kind": "uniform", "radiance": 0.01}):
        capture(
            {
                "scene": scene,
                "sensor": {"kind": "ccd", "rows": 8, "columns": 8, "pitch_m": 5e-6},
                "sampling": {"sampler": sampler, "samples_per_pixel": 4, "seed": 1, "method": "monte_carlo"},
                "output_quantity": "filtered_radiance",
            }
        )
print(f"numba kernels compiled and cached in {time.perf_counter() - t0:.1f} s")
