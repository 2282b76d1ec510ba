"""Set-up consistency: README commands, .ci/run, Dockerfile, .dockerignore, pyproject and docs/ agree
(no Docker engine here)."""

import fnmatch
import re
import shlex
import subprocess
import tomllib
from pathlib import Path

from fastapi.testclient import TestClient

from service.app.settings import DEFAULT_HOST, DEFAULT_PORT, Settings

ROOT = Path(__file__).resolve().parent.parent


def _code_blocks(text):
    return [b.strip() for b in re.findall(r"```(?:bash|sh)?\n(.*?)```", text, flags=re.S)]


def test_readme_starts_with_serve_then_test_commands_and_ci_runs_the_test_command():
    text = (ROOT / "README.md").read_text()
    blocks = _code_blocks(text)
    serve, test = blocks[0], blocks[1]
    assert "python -m service serve" in serve
    assert "pytest" in test
    bash_blocks = [b.strip() for b in re.findall(r"^```bash\n(.*?)^```$", text, flags=re.S | re.M)]
    assert bash_blocks[:2] == [serve, test], "the serve and test commands must be the first two ```bash blocks"
    # .ci/run runs the README's test command verbatim: written out, or read from README.md when it runs
    ci = (ROOT / ".ci" / "run").read_text()
    extract = next((line for line in ci.splitlines() if line.startswith("cmd=$(")), None)
    if extract is None:
        assert test in ci.splitlines(), ".ci/run must run the README's test command verbatim"
    else:
        got = subprocess.run(["bash", "-c", extract[len("cmd=$(") : -1]], cwd=ROOT, capture_output=True, text=True)
        assert got.stdout.strip() == test, ".ci/run must extract the README's test command"
        assert 'bash -c "$cmd"' in ci, ".ci/run must run the command it extracts"


def _dockerfile():
    lines = []
    for raw in (ROOT / "Dockerfile").read_text().replace("\\\n", " ").splitlines():
        raw = raw.strip()
        if raw and not raw.startswith("#"):
            lines.append(raw)
    return lines


def _dockerignore():
    lines = (ROOT / ".dockerignore").read_text().splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith("#")]


def _image_scripts(ins):
    """{path in the image: path in the checkout} of the scripts the Dockerfile installs from docker/."""
    found = {}
    for run in ins["RUN"]:
        for m in re.finditer(r"install -m 0?755 (?:/src/)?(docker/\S+) (/\S+)", run):
            found[m.group(2)] = m.group(1)
    return found


def test_dockerfile_matches_pyproject_and_service():
    lines = _dockerfile()
    ins = {}
    for line in lines:
        word, _, rest = line.partition(" ")
        ins.setdefault(word.upper(), []).append(rest.strip())
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    # base image satisfies requires-python; bookworm, whose apt has libllvm19 (Mitsuba's LLVM variant)
    assert ins["FROM"][0].startswith("python:3.11") and "bookworm" in ins["FROM"][0]
    assert pyproject["project"]["requires-python"] == ">=3.11"
    assert any("libllvm19" in r and "libatomic1" in r for r in ins["RUN"]), "Dr.Jit needs libLLVM 19 and libatomic"
    # the source is copied in one layer (COPY . ./, what .dockerignore admits): every package pyproject
    # installs, pyproject's readme, the licence file and the image's scripts are admitted, and exist
    assert ins["COPY"][1:] == [". /src/"], "after pyproject.toml, the build context is copied in one layer"
    patterns = _dockerignore()
    packages = [p.rstrip("*") for p in pyproject["tool"]["setuptools"]["packages"]["find"]["include"]]
    for path in [f"{pkg}/__init__.py" for pkg in packages] + ["README.md", "LICENSE", *_image_scripts(ins).values()]:
        assert (ROOT / path).exists(), path
        assert not _ignored(path, patterns), f".dockerignore keeps {path} out of the image"
    # dependencies in their own layer: pyproject.toml is copied alone and installed from before any source
    assert shlex.split(ins["COPY"][0])[:-1] == ["pyproject.toml"]
    order = [(line.partition(" ")[0].upper(), line.partition(" ")[2]) for line in lines]
    first_source = next(i for i, (w, rest) in enumerate(order) if w == "COPY" and "pyproject.toml" not in rest)
    deps = [i for i, (w, rest) in enumerate(order) if w == "RUN" and "pip install -r" in rest]
    assert deps and deps[0] < first_source, "dependencies must be installed before the source is copied"
    install = [
        rest for w, rest in order[first_source:] if w == "RUN" and re.search(r"pip install\b.*\s(\.|/src)(\s|$)", rest)
    ]
    assert install and "--no-deps" in install[0], "the package itself is installed last, without dependencies"
    # non-root user
    assert ins["USER"][-1] not in ("root", "0")
    # the exposed port is the one the default role (api) serves and the health check probes: the entrypoint's
    # api role serves on SENSORIUM_PORT, which the image sets; the HEALTHCHECK script probes /v1/health there
    port = int(ins["EXPOSE"][0].split()[0])
    env = dict(kv.split("=", 1) for e in ins["ENV"] for kv in shlex.split(e) if "=" in kv)
    assert env["SENSORIUM_PORT"] == str(port) and env["SENSORIUM_HOST"] == "0.0.0.0"
    assert port == DEFAULT_PORT and DEFAULT_HOST == "127.0.0.1"
    assert ins["ENTRYPOINT"] == ['["sensorium-entrypoint"]'] and ins["CMD"] == ['["api"]']
    assert ins["HEALTHCHECK"][0].endswith('CMD ["sensorium-healthcheck"]')
    scripts = {dest: ROOT / src for dest, src in _image_scripts(ins).items()}
    entrypoint = scripts["/usr/local/bin/sensorium-entrypoint"].read_text()
    assert 'exec python -m service serve "$@"' in entrypoint and "${SENSORIUM_PORT:-8000}" in entrypoint
    assert "/v1/health" in entrypoint and "'8000'" in scripts["/usr/local/bin/sensorium-healthcheck"].read_text()
    # the data directory (job database, results) is the settings' data_dir, a volume owned by the user
    assert env["SENSORIUM_DATA_DIR"] == "/data" and ins["VOLUME"] == ['["/data"]']
    assert (ROOT / "service" / "__main__.py").exists()


def test_health_route_the_healthcheck_uses_exists():
    from api.app import create_app

    assert TestClient(create_app()).get("/v1/health").status_code == 200


def test_physics_packages_do_not_import_the_web_framework():
    for pkg in ("service", "sensor_models", "display_models"):
        for path in (ROOT / pkg).rglob("*.py"):
            text = path.read_text()
            assert not re.search(r"^\s*(from|import)\s+(fastapi|starlette)", text, flags=re.M), path


def _ignored(path, patterns):
    """Docker's .dockerignore rule, simplified: the last pattern matching the path or a parent folder wins."""
    parts = path.split("/")
    ignored = False
    for pat in patterns:
        neg = pat.startswith("!")
        pat = pat.lstrip("!").rstrip("/")
        candidates = ["/".join(parts[: i + 1]) for i in range(len(parts))]
        if pat.startswith("**/"):
            pat, candidates = pat[3:], [c.rsplit("/", 1)[-1] for c in candidates]
        if any(fnmatch.fnmatchcase(c, pat) for c in candidates):
            ignored = not neg
    return ignored


def test_dockerignore_keeps_what_the_image_copies_and_nothing_else():
    patterns = _dockerignore()
    copied = [src for c in (r for r in _dockerfile() if r.upper().startswith("COPY ")) for src in shlex.split(c)[1:-1]]
    for src in (c for c in copied if c != "."):  # "." is the whole context: what .dockerignore admits
        assert (ROOT / src).exists(), src
        assert not _ignored(src, patterns), f".dockerignore excludes {src}, which the Dockerfile copies"
    assert not _ignored("service/engine/imaging.py", patterns)
    for path in (
        ".venv/bin/python",
        ".git/HEAD",
        "service/__pycache__/x.pyc",
        "sensorium.egg-info/PKG-INFO",
        ".pytest_cache/v",
        "benchmarks/out/x",
        "tests/test_setup.py",
        "tests/docker/check_image.py",
        "docs/deployment.md",
        "docker-compose.yml",
        "Dockerfile",
    ):
        assert _ignored(path, patterns), f".dockerignore lets {path} into the build context"


def _links(path):
    """(file, anchor) of each relative Markdown link of ``path`` (file "" for a link within the page)."""
    out = []
    for target in re.findall(r"\]\(([^)\s]+)\)", path.read_text()):
        if "://" not in target:
            file, _, anchor = target.partition("#")
            out.append((file, anchor))
    return out


def _anchors(path):
    """GitHub's anchors of the headings of a Markdown file: lower case, punctuation dropped, spaces → '-'."""
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    heads = re.findall(r"^#+\s+(.+?)\s*$", text, flags=re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in heads}


def test_readme_maps_every_docs_page_and_every_link_resolves():
    pages = sorted((ROOT / "docs").glob("*.md"))
    assert pages, "docs/ has no pages"
    readme_links = {(ROOT / file).resolve() for file, _ in _links(ROOT / "README.md") if file}
    for page in pages:
        assert page.resolve() in readme_links, f"README.md does not link {page.relative_to(ROOT)}"
    for doc in [ROOT / "README.md", *pages, *sorted((ROOT / "benchmarks").glob("*.md"))]:
        for file, anchor in _links(doc):
            target = (doc.parent / file) if file else doc
            assert target.exists(), f"{doc.relative_to(ROOT)} links to a missing {file}"
            if anchor and target.suffix == ".md":
                assert anchor in _anchors(target), f"{doc.relative_to(ROOT)} links to a missing {file}#{anchor}"


def test_settings_page_lists_every_setting():
    text = (ROOT / "docs" / "settings.md").read_text()
    for name, f in Settings.model_fields.items():
        env = f.validation_alias.choices[0] if f.validation_alias is not None else f"SENSORIUM_{name.upper()}"
        assert f"`{env}`" in text, f"docs/settings.md does not list {env}"
