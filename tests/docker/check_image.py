#!/usr/bin/env python3
"""Build the Sensorium image from the project's Dockerfile with buildah and run it for real.

No Docker daemon is needed: ``buildah bud --isolation chroot`` builds the Dockerfile and ``buildah run
--isolation chroot --network host`` runs the image's commands (the recipe is in docs/deployment.md). Steps:

1. tools: buildah and debootstrap (installed with apt when missing and run as root, unless ``--no-install``), and the
   ``default_ulimits`` of /etc/containers/containers.conf (written when missing and run as root);
2. base image: ``python:3.11-slim-bookworm`` is used when the container storage has it; otherwise a stand-in
   of the same shape is made from Debian's packages with debootstrap and kept in the storage under that name,
   so later runs reuse it (``--rebuild-base`` makes it again);
3. build: ``git archive`` of the checkout (committed files, plus uncommitted changes to tracked files) into an
   empty folder, built with ``--layers`` (the dependency layer is reused while pyproject.toml is unchanged);
4. the Dask roles: ``scheduler`` and ``worker tcp://…`` from the image; the worker must register with the
   scheduler and run a task there as the non-root user;
5. the API, started with the image's own ENTRYPOINT and CMD, pointed at that scheduler; the image's HEALTHCHECK
   command must succeed; then over HTTP a capture, a 3-D (Mitsuba) capture, a display and, when the API has
   ``/v1/jobs``, a job (submitted, polled to ``succeeded``, its result fetched); the serving process and the
   files it writes must belong to the image's non-root user.

Exit status 0 when every check passes, 1 on a failed check, 77 when the tools are missing (skip).  A JSON
summary with the time of every step is printed last (and written to ``--summary FILE``).
Standard library only: runs under any Python 3.11.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BASE = "docker.io/library/python:3.11-slim-bookworm"
STAND_IN_LABEL = "org.sensorium.base-stand-in"
CONTAINERS_CONF = Path("/etc/containers/containers.conf")
SKIP = 77

TIMES: dict[str, float] = {}
NOTES: list[str] = []


class CheckFailed(Exception):
    pass


def log(msg: str) -> None:
    print(f"[check_image {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def check(cond: bool, what: str) -> None:
    if not cond:
        raise CheckFailed(what)
    log(f"ok: {what}")


@contextlib.contextmanager
def step(name: str):
    log(f"--- {name}")
    t0 = time.monotonic()
    try:
        yield
    finally:
        TIMES[name] = round(time.monotonic() - t0, 1)
        log(f"--- {name}: {TIMES[name]} s")


# the container storage: overlay in its own root where the kernel mounts overlay file systems (layers are cheap),
# else vfs in the default root (each layer a full copy: slow, large); chosen by choose_storage()
STORAGE: list[str] = ["--storage-driver", "vfs"]
OVERLAY_ROOT = ("/var/lib/containers/storage-overlay", "/run/containers/storage-overlay")


def overlay_mounts() -> bool:
    """Whether this machine mounts an overlay file system (a probe in a temporary folder)."""
    if os.geteuid() != 0:
        return False
    d = Path(tempfile.mkdtemp(prefix="sensorium-overlay-probe-", dir="/var/tmp"))
    try:
        for sub in ("l", "u", "w", "m"):
            (d / sub).mkdir()
        (d / "l/f").write_text("x")
        opts = f"lowerdir={d}/l,upperdir={d}/u,workdir={d}/w"
        r = subprocess.run(["mount", "-t", "overlay", "overlay", "-o", opts, str(d / "m")], capture_output=True)
        if r.returncode != 0:
            return False
        ok = (d / "m/f").read_text() == "x"
        subprocess.run(["umount", str(d / "m")], capture_output=True)
        return ok
    except OSError:
        return False
    finally:
        shutil.rmtree(d, ignore_errors=True)


def choose_storage(driver: str) -> str:
    global STORAGE
    if driver == "auto":
        driver = "overlay" if overlay_mounts() else "vfs"
    if driver == "overlay":
        STORAGE = ["--storage-driver", "overlay", "--root", OVERLAY_ROOT[0], "--runroot", OVERLAY_ROOT[1]]
    else:
        STORAGE = ["--storage-driver", "vfs"]
    log(f"container storage: {' '.join(STORAGE)}")
    return driver


def buildah(*args: str, check_rc: bool = True, quiet: bool = False, **kw) -> subprocess.CompletedProcess:
    cmd = ["buildah", *STORAGE, *args]
    if not quiet:
        log("+ " + " ".join(cmd))
    r = subprocess.run(cmd, text=True, capture_output=True, **kw)
    if check_rc and r.returncode != 0:
        raise CheckFailed(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return r


# ---------------------------------------------------------------------------------------------------- 1. tools


def ensure_tools(install: bool) -> bool:
    missing = [t for t in ("buildah", "debootstrap") if shutil.which(t) is None]
    if missing and install and os.geteuid() == 0:
        log(f"installing {missing} with apt")
        subprocess.run(["apt-get", "update", "-q"], check=True)
        subprocess.run(
            ["apt-get", "install", "-y", "-q", *missing],
            check=True,
            env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
        )
        missing = [t for t in ("buildah", "debootstrap") if shutil.which(t) is None]
    if missing:
        log(f"SKIP: {' and '.join(missing)} not installed (apt-get install buildah debootstrap, or run this as root)")
        return False
    ensure_ulimits()
    return True


def ensure_ulimits() -> None:
    """The OCI runtime here refuses to raise resource limits: ask for no more than the process has."""
    text = CONTAINERS_CONF.read_text() if CONTAINERS_CONF.exists() else ""
    if "default_ulimits" in text:
        return
    nproc = min(32768, resource.getrlimit(resource.RLIMIT_NPROC)[1])
    nofile = min(20000, resource.getrlimit(resource.RLIMIT_NOFILE)[1])
    line = f'default_ulimits = ["nproc={nproc}:{nproc}", "nofile={nofile}:{nofile}"]'
    if os.geteuid() != 0:
        log(f"warning: {CONTAINERS_CONF} has no default_ulimits and this is not root; builds may fail to set rlimits")
        return
    if "[containers]" in text:
        text = text.replace("[containers]", "[containers]\n" + line, 1)
    else:
        text = text + ("\n" if text and not text.endswith("\n") else "") + "[containers]\n" + line + "\n"
    CONTAINERS_CONF.parent.mkdir(parents=True, exist_ok=True)
    CONTAINERS_CONF.write_text(text)
    log(f"wrote {line} to {CONTAINERS_CONF}")


# ----------------------------------------------------------------------------------------------- 2. base image


def image_exists(name: str) -> bool:
    return buildah("inspect", "--type", "image", name, check_rc=False, quiet=True).returncode == 0


def ensure_base(rebuild: bool, mirror: str) -> str:
    if image_exists(BASE) and not rebuild:
        label = json.loads(buildah("inspect", "--type", "image", BASE, quiet=True).stdout)
        labels = (label.get("Docker", {}).get("config") or {}).get("Labels") or {}
        kind = "debootstrap stand-in" if STAND_IN_LABEL in labels else "image"
        log(f"base {BASE}: cached ({kind})")
        return "cached"
    if os.geteuid() != 0:
        raise CheckFailed(f"{BASE} is not in the container storage and making the stand-in needs root")
    if image_exists(BASE):
        buildah("rmi", "-f", BASE)
    work = Path(tempfile.mkdtemp(prefix="sensorium-base-", dir="/var/tmp"))
    rootfs = work / "rootfs"
    try:
        log(f"making a stand-in for {BASE} with debootstrap from {mirror}")
        subprocess.run(
            ["debootstrap", "--variant=minbase", "bookworm", str(rootfs), mirror], check=True, stdout=subprocess.DEVNULL
        )
        shutil.copy("/etc/resolv.conf", rootfs / "etc/resolv.conf")
        subprocess.run(
            [
                "chroot",
                str(rootfs),
                "sh",
                "-c",
                "apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "
                "python3.11 python3.11-venv python3-pip ca-certificates && ln -sf /usr/bin/python3.11 "
                "/usr/local/bin/python && ln -sf /usr/bin/pip3 /usr/local/bin/pip && "
                "rm -f /usr/lib/python3.11/EXTERNALLY-MANAGED && apt-get clean && rm -rf /var/lib/apt/lists/*",
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        # HTTPS to the package index goes through this machine's trust store: the stand-in carries it
        shutil.copy("/etc/ssl/certs/ca-certificates.crt", rootfs / "etc/ssl/certs/ca-certificates.crt")
        (rootfs / "etc/resolv.conf").write_text("")
        c = buildah("from", "scratch").stdout.strip()
        try:
            mnt = buildah("mount", c).stdout.strip()
            subprocess.run(f"tar -C {rootfs} -cf - . | tar -C {mnt} -xpf -", shell=True, check=True)
            buildah("umount", c)
            buildah(
                "config",
                "--cmd",
                '["python3"]',
                "--env",
                "PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
                "--env",
                "LANG=C.UTF-8",
                "--label",
                f"{STAND_IN_LABEL}=debootstrap bookworm, Debian python3.11",
                c,
            )
            buildah("commit", "--format", "docker", "--rm", c, BASE)
        except BaseException:
            buildah("rm", c, check_rc=False)
            raise
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return "made"


# ---------------------------------------------------------------------------------------------------- 3. build


def source_tree(dest: Path, rev: str | None) -> str:
    """A clean tree: what git tracks (with uncommitted changes to tracked files when ``rev`` is None); outside
    a git checkout, a copy of the tree (the .dockerignore allow-list keeps the rest out of the build)."""
    if not (ROOT / ".git").exists():
        shutil.copytree(ROOT, dest, dirs_exist_ok=True, ignore=shutil.ignore_patterns(".venv", "__pycache__", "*.pyc"))
        return "a copy of the tree (not a git checkout)"
    if rev is None:
        stash = subprocess.run(["git", "stash", "create"], cwd=ROOT, capture_output=True, text=True, check=True)
        rev = stash.stdout.strip() or "HEAD"
    archive = subprocess.Popen(["git", "archive", "--format=tar", rev], cwd=ROOT, stdout=subprocess.PIPE)
    subprocess.run(["tar", "-x", "-C", str(dest)], stdin=archive.stdout, check=True)
    if archive.wait() != 0:
        raise CheckFailed(f"git archive {rev} failed")
    return f"git archive {rev}"


def build(tag: str, rev: str | None, layers: bool) -> None:
    src = Path(tempfile.mkdtemp(prefix="sensorium-src-", dir="/var/tmp"))
    try:
        used = source_tree(src, rev)
        log(f"build context: {used} (.dockerignore applies)")
        args = ["bud", "--format", "docker", "--isolation", "chroot", "--network", "host", "--pull=never", "-t", tag]
        if layers:
            args.append("--layers")
        cmd = ["buildah", *STORAGE, *args, str(src)]
        log("+ " + " ".join(cmd))
        p = subprocess.Popen(cmd, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        dropped = []
        for line in p.stdout:  # streamed: the build's progress is the log of this step
            print(line, end="", flush=True)
            low = line.lower()
            if "warn" in low and ("healthcheck" in low or "not supported" in low or "ignored" in low):
                dropped.append(line.strip())
        if p.wait() != 0:
            raise CheckFailed(f"buildah bud failed ({p.returncode})")
        if dropped:
            raise CheckFailed(f"the build dropped part of the Dockerfile: {dropped}")
    finally:
        shutil.rmtree(src, ignore_errors=True)


def image_config(tag: str) -> dict:
    data = json.loads(buildah("inspect", "--type", "image", tag, quiet=True).stdout)
    return data["Docker"]["config"]


# ----------------------------------------------------------------------------------------- running containers


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Container:
    """A working container of the image; its processes are started with ``buildah run`` and ended by PID."""

    def __init__(self, tag: str):
        self.name = buildah("from", "--pull=never", tag).stdout.strip().splitlines()[-1]
        self.procs: list[tuple[str, subprocess.Popen, Path]] = []

    def run(self, argv: list[str], env: dict[str, str] | None = None, timeout: float = 120, user: str | None = None):
        args = ["run", "--isolation", "chroot", "--network", "host"]
        for k, v in (env or {}).items():
            args += ["--env", f"{k}={v}"]
        if user:
            args += ["--user", user]
        return buildah(*args, self.name, "--", *argv, check_rc=False, quiet=True, timeout=timeout)

    def start(self, label: str, argv: list[str], env: dict[str, str]) -> subprocess.Popen:
        logf = Path(tempfile.mkstemp(prefix=f"sensorium-{label}-", suffix=".log")[1])
        cmd = ["buildah", *STORAGE, "run", "--isolation", "chroot", "--network", "host"]
        for k, v in env.items():
            cmd += ["--env", f"{k}={v}"]
        cmd += [self.name, "--", *argv]
        log(f"+ {' '.join(cmd)}  (log {logf})")
        fh = open(logf, "w")  # noqa: SIM115  (closed with the process)
        p = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append((label, p, logf))
        return p

    def tail(self, label: str, n: int = 4000) -> str:
        for lab, _, logf in self.procs:
            if lab == label:
                return logf.read_text(errors="replace")[-n:]
        return ""

    def close(self) -> None:
        for label, p, logf in reversed(self.procs):
            if p.poll() is None:
                # the processes this script started: their session (buildah run and the command under it)
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGTERM)
                try:
                    p.wait(20)
                except subprocess.TimeoutExpired:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(p.pid, signal.SIGKILL)
                    p.wait(10)
            with contextlib.suppress(OSError):
                logf.unlink()
        buildah("rm", self.name, check_rc=False)


def session_uids(p: subprocess.Popen, needle: str) -> list[int]:
    """Real uids of the processes in ``p``'s session whose command line contains ``needle``."""
    sid = os.getsid(p.pid)
    uids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if os.getsid(int(d.name)) != sid:
                continue
            cmdline = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            if needle in cmdline and not cmdline.startswith("buildah"):  # not buildah run / its chroot helpers
                status = (d / "status").read_text()
                uids.append(int(next(x for x in status.splitlines() if x.startswith("Uid:")).split()[1]))
        except (OSError, ProcessLookupError):
            continue
    return uids


def http(method: str, url: str, body: dict | None = None, timeout: float = 120) -> tuple[int, dict[str, str], bytes]:
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method, headers={"content-type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read()


def healthcheck_argv(cfg: dict) -> list[str]:
    test = (cfg.get("Healthcheck") or {}).get("Test") or []
    check(bool(test) and test[0] in ("CMD", "CMD-SHELL"), f"the image has a HEALTHCHECK command ({test})")
    return test[1:] if test[0] == "CMD" else ["/bin/sh", "-c", test[1]]


def wait_healthy(
    c: Container, argv: list[str], env: dict[str, str], proc: subprocess.Popen, label: str, limit_s: float
) -> float:
    t0 = time.monotonic()
    last = None
    while time.monotonic() - t0 < limit_s:
        if proc.poll() is not None:
            raise CheckFailed(f"{label} exited with {proc.returncode} before it was healthy:\n{c.tail(label)}")
        last = c.run(argv, env=env, timeout=30)
        if last.returncode == 0:
            return time.monotonic() - t0
        time.sleep(1)
    raise CheckFailed(
        f"{label}: HEALTHCHECK did not succeed in {limit_s} s: {last and last.stderr[-500:]}\n{c.tail(label)}"
    )


# ------------------------------------------------------------------------------------------------ 4. the roles

CLUSTER_CHECK = """
import json, os, sys
from distributed import Client
client = Client(sys.argv[1], timeout=60)
client.wait_for_workers(int(sys.argv[2]), timeout=120)
info = client.scheduler_info(n_workers=-1)
def probe():
    import os, service.app.settings as s
    return os.getuid()
uids = client.run(probe)  # on every worker
print(json.dumps({"workers": len(info["workers"]), "uids": sorted(uids.values())}))
client.close()
"""


WORKERS = 2  # as in docker-compose.yml


def check_roles(c: Container, cfg: dict, hc: list[str], user_uid: int) -> str:
    """A scheduler and two workers started with the image's entrypoint, as docker-compose.yml starts them
    (plus loopback addresses and free ports: they share this machine's network)."""
    sched_port, sched_http = free_port(), free_port()
    address = f"tcp://127.0.0.1:{sched_port}"
    entry = cfg.get("Entrypoint") or []
    r = c.run([*entry, "worker"], timeout=60)
    check(
        r.returncode == 2 and "scheduler's address" in r.stderr, f"a worker without an address is refused: {r.stderr}"
    )
    s_env = {"SENSORIUM_ROLE_FILE": "/tmp/sensorium-role-scheduler"}
    sched_argv = [*entry, "scheduler", "--host", "127.0.0.1", "--port", str(sched_port)]
    sched = c.start("scheduler", [*sched_argv, "--dashboard-address", f"127.0.0.1:{sched_http}"], s_env)
    t = wait_healthy(c, hc, s_env, sched, "scheduler", 120)
    log(f"ok: the scheduler's HEALTHCHECK succeeded after {t:.1f} s")
    for k in range(1, WORKERS + 1):
        w_env = {"SENSORIUM_ROLE_FILE": f"/tmp/sensorium-role-worker-{k}"}
        argv = [*entry, "worker", address, "--nworkers", "1", "--nthreads", "1"]
        argv += ["--host", "127.0.0.1", "--dashboard-address", f"127.0.0.1:{free_port()}"]
        worker = c.start(f"worker-{k}", argv, w_env)
        t = wait_healthy(c, hc, w_env, worker, f"worker-{k}", 120)
        log(f"ok: worker-{k}'s HEALTHCHECK succeeded after {t:.1f} s")
    r = c.run(["python", "-c", CLUSTER_CHECK, address, str(WORKERS)], timeout=240)
    check(r.returncode == 0, f"a client in the image reaches the scheduler: {r.stderr[-1500:]}")
    got = json.loads(r.stdout.strip().splitlines()[-1])
    check(got["workers"] == WORKERS, f"the {WORKERS} workers registered with the scheduler ({got})")
    check(got["uids"] == [user_uid] * WORKERS, f"tasks run on every worker as the image's user, uid {user_uid} ({got})")
    uids = session_uids(sched, "scheduler")
    check(bool(uids) and all(u == user_uid for u in uids), f"the scheduler process runs as the image's user: {uids}")
    return address


# -------------------------------------------------------------------------------------------------- 5. the API

CAPTURE = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 24, "columns": 24, "pitch_m": 5e-6, "fill_factor": 1.0},
    "sampling": {"sampler": "jittered", "samples_per_pixel": 4, "seed": 1, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}
CAPTURE_3D = {
    "scene": {"kind": "mitsuba", "builtin": "cornell_box"},
    "camera": {"origin": [0, 0, 3.9], "target": [0, 0, 0], "up": [0, 1, 0]},
    "sensor": {"kind": "ccd", "rows": 16, "columns": 16, "pitch_m": 5e-6},
    "optics": {"kind": "pinhole", "focal_length_m": 4.4e-4, "f_number": 8},
    "sampling": {"samples_per_pixel": 4, "seed": 1},
}
DISPLAY = {
    "image": {"values": [[0, 255, 0], [255, 64, 255], [0, 255, 0]]},
    "display": {"kind": "crt", "mask": "shadow_mask"},
    "oversampling": 4,
}


def find_key(obj, key: str):
    """The first value of ``key`` anywhere in a JSON document."""
    if isinstance(obj, dict):
        if key in obj:
            return obj[key]
        obj = list(obj.values())
    if isinstance(obj, list):
        for item in obj:
            if isinstance(item, (dict, list)) and (found := find_key(item, key)) is not None:
                return found
    return None


def check_api(
    c: Container, cfg: dict, hc: list[str], user: str, user_uid: int, scheduler: str | None, workers: int
) -> None:
    port = free_port()
    env = {"SENSORIUM_HOST": "127.0.0.1", "SENSORIUM_PORT": str(port), "SENSORIUM_ROLE_FILE": "/tmp/sensorium-role-api"}
    # small integration tiles, so that TILED (below) is split into tile tasks over the workers
    env["SENSORIUM_TILE_SAMPLES"] = str(TILE_SAMPLES)
    if scheduler:
        env["SENSORIUM_DASK_SCHEDULER"] = scheduler
    argv = [*(cfg.get("Entrypoint") or []), *(cfg.get("Cmd") or [])]
    check(bool(argv), f"the image has a default command ({argv})")
    api = c.start("api", argv, env)
    t = wait_healthy(c, hc, env, api, "api", 180)
    log(f"ok: the API's HEALTHCHECK succeeded after {t:.1f} s")
    TIMES["api healthy after"] = round(t, 1)
    base = f"http://127.0.0.1:{port}"

    st, _, body = http("GET", f"{base}/v1/health")
    check(st == 200, f"GET /v1/health from the host: {st} {body[:200]!r}")

    t0 = time.monotonic()
    st, _, body = http("POST", f"{base}/v1/captures", CAPTURE)
    TIMES["first capture"] = round(time.monotonic() - t0, 2)  # numba kernels: compiled in the image, not here
    check(st == 200, f"POST /v1/captures (zone plate, 24×24, 4 spp): {st} {body[:300]!r}")
    cap = json.loads(body)
    check(
        len(cap["mean"]) == 24 and len(cap["mean"][0]) == 24 and "std_error" in cap,
        "the capture has 24×24 means and standard errors",
    )

    st, _, body = http("POST", f"{base}/v1/captures", CAPTURE_3D, timeout=300)
    check(st == 200, f"POST /v1/captures (Mitsuba Cornell box, 16×16, 4 spp): {st} {body[:400]!r}")
    cap3 = json.loads(body)
    check(max(max(row) for row in cap3["mean"]) > 0, "the Mitsuba capture sees light")
    renderer = find_key(cap3, "renderer") or {}
    check(
        renderer.get("variant") == "llvm_ad_spectral", f"Mitsuba runs its LLVM variant (DRJIT_LIBLLVM_PATH): {renderer}"
    )

    st, headers, body = http("POST", f"{base}/v1/displays?format=png", DISPLAY)
    check(
        st == 200 and body[:8] == b"\x89PNG\r\n\x1a\n", f"POST /v1/displays?format=png (CRT): {st}, {len(body)} bytes"
    )

    st, _, body = http("GET", f"{base}/openapi.json")
    paths = json.loads(body).get("paths", {}) if st == 200 else {}
    if "/v1/jobs" in paths:
        check_job(base, scheduler, workers)
    else:
        NOTES.append("job step SKIPPED: this API has no /v1/jobs (the jobs API is not in this tree)")
        log("SKIP: job step — the API has no /v1/jobs route in this tree")

    uids = session_uids(api, "service")
    check(
        bool(uids) and all(u == user_uid for u in uids),
        f"the serving process runs as {user} (uid {user_uid}), not root: {uids}",
    )
    r = c.run(["id", "-u"], env=env)
    check(
        r.returncode == 0 and int(r.stdout.strip()) == user_uid,
        f"the image's default user is uid {user_uid}: {r.stdout.strip()}",
    )
    # whatever the service wrote under its home (data directory, assets) belongs to the user
    r = c.run(
        ["sh", "-c", f"find /home/{user} /data -xdev ! -user {user} 2>/dev/null | head -n 5"], env=env, user="root"
    )
    check(r.stdout.strip() == "", f"nothing under /home/{user} or /data belongs to another user: {r.stdout.strip()!r}")


TILE_SAMPLES = 16384
TILED = {  # 96 × 96 × 16 = 147 456 samples: over the 8 tiles' worth below which a job runs whole on one worker
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 96, "columns": 96, "pitch_m": 5e-6, "fill_factor": 1.0},
    "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 2, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}
RETINA = {
    "scene": {"kind": "grating", "frequency_cycles_per_m": 3000},
    "sensor": {"kind": "retina", "field_deg": [0.25, 0.25], "center_ecc_deg": [3, 0]},
    "output_quantity": "isomerizations",
}


def check_job(base: str, scheduler: str | None, workers: int) -> None:
    """Jobs through the API on the cluster: a small zone plate (one task), a zone plate split into tile tasks,
    a cone-mosaic capture, each polled to ``succeeded``; the result's EXR is the synchronous endpoint's, byte for
    byte."""
    for name, request in (("zone plate", CAPTURE), ("tiled zone plate", TILED), ("retina", RETINA)):
        st, headers, body = http("POST", f"{base}/v1/jobs", {"kind": "capture", "request": request})
        check(st == 202, f"POST /v1/jobs ({name} capture): {st} {body[:300]!r}")
        job = json.loads(body)
        location = headers.get("location") or headers.get("Location") or f"/v1/jobs/{job['id']}"
        t0 = time.monotonic()
        while job.get("state") not in ("succeeded", "failed", "cancelled") and time.monotonic() - t0 < 180:
            time.sleep(0.5)
            st, _, body = http("GET", base + location)
            job = json.loads(body)
        check(job.get("state") == "succeeded", f"the {name} job succeeded: {json.dumps(job)[:600]}")
        if request is TILED:
            tiles = (job.get("progress") or {}).get("tiles", 0)
            check(tiles > 8, f"the {name} job was split into tile tasks: {job.get('progress')}")
        st, _, mine = http("GET", f"{base}{location}/result?format=exr")
        check(st == 200 and len(mine) > 0, f"GET {location}/result?format=exr: {st}, {len(mine)} bytes")
        st, _, sync = http("POST", f"{base}/v1/captures?format=exr", request)
        check(mine == sync, f"the {name} job's EXR is the synchronous capture's, byte for byte ({len(mine)} bytes)")
    st, _, body = http("GET", f"{base}/v1/health")
    jobs = json.loads(body).get("jobs") or {}
    if scheduler:
        check(
            jobs.get("scheduler") == scheduler and jobs.get("workers") == workers,
            f"the API ran the jobs on the scheduler it was given, with its {workers} workers: {jobs}",
        )


# --------------------------------------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tag", default="localhost/sensorium:test")
    ap.add_argument(
        "--rev",
        default=None,
        help="git revision to build (default: the checkout, with uncommitted changes to tracked files)",
    )
    ap.add_argument(
        "--no-install", action="store_true", help="do not apt-get install buildah and debootstrap when missing"
    )
    ap.add_argument("--rebuild-base", action="store_true", help="make the debootstrap stand-in base image again")
    ap.add_argument("--no-layers", action="store_true", help="build without the layer cache")
    ap.add_argument(
        "--storage",
        choices=("auto", "overlay", "vfs"),
        default="auto",
        help="container storage driver (auto: overlay where it mounts)",
    )
    ap.add_argument("--keep-dangling", action="store_true", help="do not remove the previous builds' untagged images")
    ap.add_argument("--no-roles", action="store_true", help="skip the scheduler and worker roles")
    ap.add_argument("--mirror", default=os.environ.get("SENSORIUM_DEBIAN_MIRROR", "http://deb.debian.org/debian"))
    ap.add_argument("--summary", type=Path, default=None, help="write the JSON summary here")
    args = ap.parse_args(argv)

    summary: dict = {"ok": False, "times_s": TIMES, "notes": NOTES}
    t_all = time.monotonic()
    containers: list[Container] = []
    try:
        with step("tools"):
            if not ensure_tools(not args.no_install):
                summary["skipped"] = "buildah or debootstrap not installed"
                return SKIP
            summary["storage"] = choose_storage(args.storage)
        with step("base image"):
            summary["base"] = ensure_base(args.rebuild_base, args.mirror)
        with step("build"):
            build(args.tag, args.rev, layers=not args.no_layers)
        cfg = image_config(args.tag)
        user = cfg.get("User") or "root"
        check(
            user not in ("", "root", "0") and not user.startswith(("0:", "root:")),
            f"the image's USER is not root ({user!r})",
        )
        hc = healthcheck_argv(cfg)
        with step("container"):
            c = Container(args.tag)
            containers.append(c)
            r = c.run(["id", "-u", user])
            check(r.returncode == 0, f"the user {user} exists in the image")
            user_uid = int(r.stdout.strip())
            check(user_uid != 0, f"{user} is uid {user_uid}, not 0")
        scheduler = None
        if not args.no_roles:
            with step("scheduler and worker roles"):
                scheduler = check_roles(c, cfg, hc, user_uid)
        with step("api"):
            check_api(c, cfg, hc, user, user_uid, scheduler, WORKERS if scheduler else 0)
        summary["ok"] = True
        return 0
    except CheckFailed as exc:
        summary["failure"] = str(exc)[:4000]
        log(f"FAILED: {exc}")
        return 1
    finally:
        for c in containers:
            for label, p, _ in c.procs:
                if not summary["ok"]:
                    print(f"----- {label} log -----\n{c.tail(label)}", flush=True)
            c.close()
        if summary["ok"] and not args.keep_dangling:
            with step("cleanup"):  # the previous builds' images and cache layers that nothing refers to
                buildah("rmi", "--prune", check_rc=False)
        TIMES["total"] = round(time.monotonic() - t_all, 1)
        text = json.dumps(summary, indent=1)
        print(text, flush=True)
        if args.summary:
            args.summary.write_text(text)


if __name__ == "__main__":
    sys.exit(main())
