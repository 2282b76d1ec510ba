"""The Docker image, built from the project's Dockerfile and run for real (tests/docker/check_image.py).

Marked ``docker``: deselected by default, run by ``.ci/run`` when buildah and debootstrap are installed
(``pytest -m docker``).  Skipped, with the reason, where the tools are missing or the user is not root.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

SCRIPT = Path(__file__).with_name("check_image.py")

pytestmark = pytest.mark.docker


def test_image_builds_serves_runs_the_roles_and_is_not_root():
    missing = [tool for tool in ("buildah", "debootstrap") if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"{' and '.join(missing)} not installed: the image cannot be built here")
    if os.geteuid() != 0:
        pytest.skip("buildah --isolation chroot and debootstrap are run as root here (not root)")
    with tempfile.TemporaryDirectory() as tmp:
        summary_path = Path(tmp) / "summary.json"
        r = subprocess.run(
            [sys.executable, str(SCRIPT), "--summary", str(summary_path)],
            capture_output=True,
            text=True,
            timeout=1800,
        )
        summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    if r.returncode == 77:
        pytest.skip(summary.get("skipped", "tools missing"))
    # the step times go to the report (-rA or -s shows them)
    print(json.dumps(summary, indent=1))
    assert r.returncode == 0, (
        f"{summary.get('failure', '')}\n----- output tail -----\n{r.stdout[-8000:]}\n{r.stderr[-3000:]}"
    )
    assert summary["ok"]
