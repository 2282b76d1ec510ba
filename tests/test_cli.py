"""The command line: python -m service capture|display request.json -o out.{exr,json,png}."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "service", *args], cwd=ROOT, capture_output=True, text=True, timeout=120
    )


def test_cli_capture_to_exr_and_json(tmp_path):
    import OpenEXR

    req = {"scene": {"kind": "uniform", "radiance": 2.5}, "sensor": {"kind": "ccd", "rows": 4, "columns": 6}}
    (tmp_path / "req.json").write_text(json.dumps(req))
    p = run("capture", str(tmp_path / "req.json"), "-o", str(tmp_path / "out.exr"))
    assert p.returncode == 0, p.stderr
    ch = OpenEXR.File(str(tmp_path / "out.exr"), separate_channels=True).channels()
    np.testing.assert_array_equal(ch["mean"].pixels, np.full((4, 6), 2.5, np.float32))
    p = run("capture", str(tmp_path / "req.json"), "-o", str(tmp_path / "out.json"))
    assert p.returncode == 0 and json.loads((tmp_path / "out.json").read_text())["mean"][0][0] == 2.5


def test_cli_bad_request_exits_2_naming_the_field(tmp_path):
    (tmp_path / "bad.json").write_text(json.dumps({"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd", "rows": 0}}))
    p = run("capture", str(tmp_path / "bad.json"))
    assert p.returncode == 2 and "sensor.rows" in p.stderr and "Traceback" not in p.stderr
