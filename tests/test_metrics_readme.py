"""The README's image-quality examples run as written (through the real HTTP app): the slanted edge with its MTF
figure and the ColorChecker with its ΔE table; their outputs are neither blank nor saturated, and the numbers the
README quotes are what the service returns."""

from __future__ import annotations

import io
import json
import shlex
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from api.app import create_app
from service.engine.limits import Limits

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def _blocks(text: str) -> list[str]:
    """The fenced code blocks of a Markdown text, in order."""
    out, cur = [], None
    for line in text.splitlines():
        if line.startswith("```"):
            if cur is None:
                cur = []
            else:
                out.append("\n".join(cur))
                cur = None
        elif cur is not None:
            cur.append(line)
    return out


def _curl(path_part: str) -> tuple[str, dict]:
    """The URL (path and query) and JSON body of the README's curl example posting to ``path_part``."""
    for block in _blocks(README):
        if path_part in block and block.lstrip().startswith("curl"):
            cmd = block.split("\n#")[0].replace("\\\n", " ")
            words = shlex.split(cmd.split("|")[0])
            url = next(w for w in words if w.startswith("http://"))
            body = json.loads(words[words.index("-d") + 1])
            return url.split("8000", 1)[1], body
    raise AssertionError(f"no README example posts to {path_part}")


@pytest.fixture(scope="module")
def client():
    return TestClient(create_app(limits=Limits()))


def test_readme_slanted_edge_mtf_example(client):
    url, body = _curl("/v1/analysis/sfr")
    r = client.post(url, json=body)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    im = np.asarray(Image.open(io.BytesIO(r.content)).convert("L"), dtype=float)
    assert im.shape[1] > 800 and im.std() > 5  # a figure, not blank
    j = client.post(url.replace("format=png", "format=json"), json=body).json()
    assert j["mtf_at_nyquist"] == pytest.approx(0.631, abs=0.0015)  # the value the README quotes
    assert abs(j["mtf_at_nyquist"] - np.sinc(0.5)) < 0.03
    esf = np.array(j["esf"]["values"])
    low, high = body["capture"]["scene"]["mean_radiance"] * np.array([0.5, 1.5])
    assert esf.min() == pytest.approx(low, rel=1e-6) and esf.max() == pytest.approx(high, rel=1e-6)  # not clipped


def test_readme_color_checker_example(client):
    url, body = _curl("/v1/analysis/color_checker")
    j = client.post(url, json=body).json()
    assert j["delta_e2000_mean"] == pytest.approx(1.25, abs=0.005)  # the value the README quotes
    assert len(j["patches"]) == 24
    rendered = np.array([p["rendered_srgb_8bit"] for p in j["patches"]])
    # neither black nor clipped: every patch has light, white 9.5 renders below 255 (cyan's red is out of the sRGB
    # gamut, so single channels may be 0)
    assert rendered.sum(axis=1).min() > 0 and rendered.max() < 255
