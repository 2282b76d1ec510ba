"""Every example of the README, run as written against the real app (issue 14): each must succeed and its output
must be neither blank (one value everywhere) nor saturated (DN at the ADC's top code, or a "clipped" warning).

The jobs example (asynchronous, two 2048² captures) is left to the jobs tests.  The README's shell is read by a
small interpreter of the forms it uses: ``curl -s -X POST 'URL' … -d '{json}'``
with ``-o FILE`` or ``| head -c N``, ``ID=$(curl -s --data-binary @FILE 'URL' | python3 …)`` (an upload; ``$ID``
is then substituted), and the Python block (run as is).  ``photo.png`` is the one file the README assumes the
reader has: the test writes a synthetic photograph there.
"""

from __future__ import annotations

import io
import json
import os
import re
import shlex
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from api.app import create_app
from service.engine.limits import Limits
from service.scenes3d.config import overridden

README = Path(__file__).resolve().parent.parent / "README.md"
CURL_HOST = "http://127.0.0.1:8000"


def blocks() -> list[str]:
    """The README's example code blocks (the Examples section up to Documentation)."""
    text = README.read_text()
    section = text[text.index("## Examples") : text.index("## Documentation")]
    return re.findall(r"```[a-z]*\n(.*?)```", section, flags=re.S)


def commands(block: str) -> list[str]:
    """Shell commands of a block: continuation lines joined, comments dropped, quoted newlines kept."""
    out, cur = [], ""
    for line in block.splitlines():
        if not cur and (not line.strip() or line.lstrip().startswith("#")):
            continue
        cur += line + "\n"
        if line.endswith("\\"):
            cur = cur[:-2] + " "
            continue
        try:
            shlex.split(cur)
        except ValueError:  # inside a quoted JSON body
            continue
        out.append(cur.strip())
        cur = ""
    return out


def _photo(path: Path) -> None:
    yy, xx = np.mgrid[0:300, 0:400]
    rgb = np.stack([xx * 255 // 399, yy * 255 // 299, 128 + 100 * np.sin(xx / 17.0) * np.cos(yy / 23.0)], axis=-1)
    Image.fromarray(np.clip(rgb, 0, 255).astype(np.uint8), "RGB").save(path)


def check_not_blank_nor_saturated(content: bytes, kind: str, where: str) -> None:
    if kind == "json":
        body = json.loads(content)
        if "mean" not in body:  # an analysis: its own figures, checked by its own tests
            assert body, f"{where}: empty"
            return
        mean = np.asarray(body["mean"], dtype=np.float64)
        assert np.all(np.isfinite(mean)), where
        if "uniform" not in json.dumps(body.get("plan", {}).get("dimensions", {})):
            assert np.ptp(mean) > 0, f"{where}: blank (one value everywhere)"
        assert mean.max() > 0, f"{where}: black"
        codes = [w["code"] for w in body.get("plan", {}).get("warnings", [])]
        assert "clipped" not in codes, f"{where}: clipped"
    elif kind == "png":
        img = np.asarray(Image.open(io.BytesIO(content)), dtype=np.float64)
        assert np.ptp(img) > 0, f"{where}: blank picture"
    elif kind == "exr":
        path = _tmp_exr(content)
        try:
            f = OpenEXR.File(path, separate_channels=True)
            vals = [np.asarray(c.pixels, dtype=np.float64) for c in f.channels().values()]
        finally:
            os.unlink(path)
        assert any(np.ptp(v) > 0 for v in vals), f"{where}: blank EXR"


def _tmp_exr(content: bytes) -> str:
    import tempfile

    fd, path = tempfile.mkstemp(suffix=".exr")
    with os.fdopen(fd, "wb") as fh:
        fh.write(content)
    return path


def run_curl(client: TestClient, cmd: str, files: Path, env: dict) -> None:
    for k, v in env.items():
        cmd = cmd.replace("\"'$" + k + "'\"", json.dumps(v))
    m = re.match(r"^(\w+)=\$\((.*)\)$", cmd, flags=re.S)
    if m:  # ID=$(curl -s --data-binary @FILE 'URL' | python3 …): an upload
        name, inner = m.groups()
        args = shlex.split(inner.split("|")[0])
        src = next(a[1:] for a in args if a.startswith("@"))
        url = next(a for a in args if a.startswith(CURL_HOST))
        resp = client.post(url[len(CURL_HOST) :], content=(files / src).read_bytes())
        assert resp.status_code == 201, resp.text
        env[name] = resp.json()["id"]
        return
    pipe = cmd.split("| head", 1)[0]
    args = shlex.split(pipe)
    assert args[0] == "curl", cmd
    url = next(a for a in args if a.startswith(CURL_HOST))
    body = json.loads(args[args.index("-d") + 1])
    resp = client.post(url[len(CURL_HOST) :], json=body)
    assert resp.status_code == 200, f"{url}: {resp.status_code} {resp.text[:400]}"
    fmt = re.search(r"format=(\w+)", url)
    kind = fmt.group(1) if fmt else "json"
    check_not_blank_nor_saturated(resp.content, kind, url)
    if "-o" in args:
        (files / args[args.index("-o") + 1]).write_bytes(resp.content)


def _ids(bs):
    return [
        f"block{i}:" + (re.search(r'"kind": "(\w+)"', b).group(1) if '"kind"' in b else "python")
        for i, b in enumerate(bs)
    ]


EXAMPLES = [b for b in blocks() if "/v1/jobs" not in b]  # the job example needs a Dask cluster: see below
JOB_EXAMPLES = [b for b in blocks() if "/v1/jobs" in b]


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    files = tmp_path_factory.mktemp("readme")
    _photo(files / "photo.png")
    with overridden(asset_dir=str(tmp_path_factory.mktemp("assets"))):
        yield TestClient(create_app(limits=Limits()), raise_server_exceptions=False), files


def test_the_readme_has_the_examples_issue_14_asks_for():
    text = "".join(EXAMPLES)
    assert '"preset": "imx363"' in text and '"kind": "image"' in text
    assert '"preset": "kaf3200me"' in text and "spectral_wavelengths_nm" in text
    assert '"kind": "color_checker"' in text


@pytest.mark.parametrize(
    "block",
    EXAMPLES,
    ids=_ids(EXAMPLES),
)
def test_readme_example_runs_and_is_neither_blank_nor_saturated(setup, block, monkeypatch):
    client, files = setup
    if "from service import capture" in block:
        monkeypatch.chdir(files)
        namespace: dict = {}
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the README's own Python example
        r = namespace["r"]
        assert np.all(np.isfinite(r.mean)) and r.mean.max() > 0
        assert not [w for w in r.plan["warnings"] if w["code"] == "clipped"]
        return
    env: dict = {}
    cmds = [c for c in commands(block) if c.startswith(("curl", "ID="))]
    assert cmds, block
    for cmd in cmds:
        run_curl(client, cmd, files, env)


@pytest.mark.slow  # two 2048² captures on the cluster: kept out of the default suite's job tests' time
def test_readme_job_example_runs_on_the_real_job_service(make_jobs_app):
    """The README's sweep (two 2048² captures) submitted, polled and fetched as it says, on a real Dask cluster."""
    from jobs_support import wait_for

    assert JOB_EXAMPLES, "the README has no job example"
    post = next(c for c in commands(JOB_EXAMPLES[0]) if c.startswith("curl") and "-d" in c)
    args = shlex.split(post)
    body = json.loads(args[args.index("-d") + 1])
    client, _ = make_jobs_app()
    r = client.post("/v1/jobs", json=body)
    assert r.status_code == 202 and r.headers["location"] == f"/v1/jobs/{r.json()['id']}", r.text
    done = wait_for(client, r.json()["id"], timeout_s=900)
    assert done["state"] == "succeeded", done
    assert len(done["children"]) == len(body["sweep"]["sensor.pitch_m"])
    for child in done["children"]:
        url = f"/v1/jobs/{child['id']}/result?format=exr"
        got = client.get(url)
        assert got.status_code == 200, got.text[:400]
        check_not_blank_nor_saturated(got.content, "exr", url)
