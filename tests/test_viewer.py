"""The web viewer and the offline API documentation: the page and its assets are served from the package (no
CDN), /docs and /redoc load only local files, and in a real browser (Debian's chromium driven by Playwright, when
both are installed) the page runs a capture and shows a picture that is not blank."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import threading
import time
from pathlib import Path

import pytest
import uvicorn
from fastapi.testclient import TestClient

from api.app import create_app
from service.engine.limits import Limits

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SCREENSHOT_COPY = os.environ.get("SENSORIUM_VIEWER_SCREENSHOT")  # optional: also copy the screenshot here


@pytest.fixture(scope="module")
def client():
    return TestClient(create_app(limits=Limits()), raise_server_exceptions=False)


def _external(html: str) -> list[str]:
    """URLs of scripts, stylesheets and images a page loads from another host."""
    refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)["']""", html)
    refs += re.findall(r"""(?:swagger_js_url|url|spec-url)\s*[:=]\s*["'](https?://[^"']+)["']""", html)
    return [u for u in refs if re.match(r"^(https?:)?//", u)]


def test_viewer_page_and_assets_are_local(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "Sensorium viewer" in r.text
    assert _external(r.text) == []
    for asset in ("/static/viewer/viewer.js", "/static/viewer/viewer.css"):
        a = client.get(asset)
        assert a.status_code == 200 and len(a.content) > 500
        assert "cdn." not in a.text and "googleapis" not in a.text
    # the page is not part of the API's schema
    assert "/" not in client.get("/openapi.json").json()["paths"]


@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_api_docs_load_only_local_assets(client, path):
    r = client.get(path)
    assert r.status_code == 200
    assert _external(r.text) == [], _external(r.text)
    assert "cdn.jsdelivr" not in r.text and "fonts.googleapis" not in r.text
    for ref in re.findall(r"""["'](/static/[^"']+)["']""", r.text):
        got = client.get(ref)
        assert got.status_code == 200 and len(got.content) > 100, ref


def test_static_files_are_package_data():
    import tomllib

    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    globs = pyproject["tool"]["setuptools"]["package-data"]["api"]
    files = [p.relative_to(ROOT / "api").as_posix() for p in (ROOT / "api" / "static").rglob("*") if p.is_file()]
    import fnmatch

    missing = [f for f in files if not any(fnmatch.fnmatch(f, g) for g in globs)]
    assert files and not missing, missing
    assert (ROOT / "api" / "static" / "redoc" / "LICENSE").exists()  # vendored ReDoc keeps its licence


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    port = _free_port()
    config = uvicorn.Config(create_app(limits=Limits()), host="127.0.0.1", port=port, log_level="warning")
    srv = uvicorn.Server(config)
    t = threading.Thread(target=srv.run, daemon=True)
    t.start()
    for _ in range(200):
        if srv.started:
            break
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    srv.should_exit = True
    t.join(timeout=10)


def _playwright():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    return sync_playwright


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (apt-get install chromium)")
@pytest.mark.skipif(_playwright() is None, reason="Playwright for Python is not installed (pip install playwright)")
def test_viewer_runs_a_capture_in_headless_chromium(server, tmp_path):
    sync_playwright = _playwright()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            external: list[str] = []
            local = (server, "blob:" + server, "data:")
            page.on("request", lambda r: external.append(r.url) if not r.url.startswith(local) else None)
            job_posts: list[str] = []
            page.on(
                "request", lambda r: job_posts.append(r.url) if r.method == "POST" and "/v1/jobs" in r.url else None
            )
            page.goto(server + "/")
            page.wait_for_function("document.getElementById('status').textContent.startsWith('ready')", timeout=30000)
            page.fill("#sensor-rows", "32")
            page.fill("#sensor-columns", "48")
            page.click("#run")
            page.wait_for_function(
                "document.getElementById('picture').complete && document.getElementById('picture').naturalWidth > 0"
                " && document.getElementById('stderr').naturalWidth > 0",
                timeout=60000,
            )
            assert page.locator("#error").is_hidden(), page.locator("#error").text_content()
            # the picture is not blank: its pixels vary (canvas read-back of the loaded PNG)
            spread = page.evaluate(
                """() => {
                    const img = document.getElementById('picture');
                    const c = document.createElement('canvas');
                    c.width = img.naturalWidth; c.height = img.naturalHeight;
                    const g = c.getContext('2d'); g.drawImage(img, 0, 0);
                    const d = g.getImageData(0, 0, c.width, c.height).data;
                    let lo = 255, hi = 0;
                    for (let i = 0; i < d.length; i += 4) { const v = d[i + 1]; if (v < lo) lo = v; if (v > hi) hi = v; }
                    return hi - lo;
                }"""
            )
            assert spread > 50, spread
            rows = page.locator("#plan-table tbody tr")
            assert rows.count() == 4  # area, direction, time, wavelength
            assert "exact" in page.locator("#plan-table").text_content()
            page.screenshot(path=str(tmp_path / "viewer.png"), full_page=True)
            if SCREENSHOT_COPY:
                shutil.copy(tmp_path / "viewer.png", SCREENSHOT_COPY)
            assert (tmp_path / "viewer.png").stat().st_size > 10000
            # with the jobs API the capture runs as a job (progress polled), else synchronously
            jobs = "/v1/jobs" in page.evaluate("() => Object.keys(OPENAPI.paths)")
            assert bool(job_posts) == jobs
            assert page.locator("#status").text_content().startswith("done")
            # downloads: the EXR (OpenEXR magic number) and the JSON of the capture shown
            with page.expect_download() as dl:
                page.click("#dl-exr")
            assert Path(dl.value.path()).read_bytes()[:4] == b"\x76\x2f\x31\x01"
            with page.expect_download() as dl:
                page.click("#dl-json")
            body = json.loads(Path(dl.value.path()).read_text())
            assert body["quantity"] == "rendered" and body["shape"] == [32, 48]
            # the retina view
            page.click("nav .tab[data-view=retina]")
            page.click("#retina-form button[type=submit]")
            page.wait_for_function("document.getElementById('retina-picture').naturalWidth > 0", timeout=60000)
            page.screenshot(path=str(tmp_path / "viewer-retina.png"))
            assert errors == [], errors
            assert external == [], external  # nothing loaded from another host
        finally:
            browser.close()
