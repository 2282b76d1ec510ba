#!/usr/bin/env python3
"""The image's HEALTHCHECK command: probes the health URL of the role the entrypoint started.

The entrypoint (docker/entrypoint.sh) writes "ROLE URL" to $SENSORIUM_ROLE_FILE (default /tmp/sensorium-role):
the API's /v1/health, or the Dask scheduler's or worker's /health.  Without that file it probes the API on
$SENSORIUM_PORT (default 8000).  Exit status 0 when the URL answers 200 within 4 s, else 1.
"""

import os
import sys
import urllib.request

role_file = os.environ.get("SENSORIUM_ROLE_FILE", "/tmp/sensorium-role")
try:
    with open(role_file) as f:
        role, url = f.read().split()[:2]
except (OSError, ValueError):
    role, url = "api", f"http://127.0.0.1:{os.environ.get('SENSORIUM_PORT', '8000')}/v1/health"
try:
    with urllib.request.urlopen(url, timeout=4) as r:
        status = r.status
except OSError as exc:
    print(f"{role}: {url}: {exc}", file=sys.stderr)
    sys.exit(1)
if status != 200:
    print(f"{role}: {url}: HTTP {status}", file=sys.stderr)
sys.exit(0 if status == 200 else 1)
