"""Which Mitsuba variant serves 3-D scenes (selected once per process), and the lock around Mitsuba.

Variants
    ``llvm_ad_spectral`` traces rays in batches through kernels that Dr.Jit compiles with LLVM (Jakob, W.,
    Speierer, S., Roussel, N., Nimier-David, M., Vicini, D., Zeltner, T., Nicolet, B., Crespo, M.,
    Leroy, V. & Zhang, Z. (2022), "Dr.Jit: A Just-In-Time Compiler for Differentiable Rendering", ACM
    Transactions on Graphics 41(4), https://doi.org/10.1145/3528223.3530099); ``scalar_spectral`` traces
    them one by one from Python: the same estimates, about 30× slower.  Both are spectral: each ray
    carries :data:`WAVELENGTHS_PER_RAY` wavelengths (nm) and returns spectral radiance in
    W·sr⁻¹·m⁻²·nm⁻¹ (Mitsuba 3: Jakob, W. et al. (2022), *Mitsuba 3 renderer*,
    https://mitsuba-renderer.org).

Selection (:func:`renderer`, from :func:`service.scenes3d.config.current`)
    ``variant`` scalar_spectral or llvm_ad_spectral forces one (llvm_ad_spectral without a probe, but
    still only where a libLLVM is found); ``auto`` takes llvm_ad_spectral where a libLLVM 19 is found and
    the LLVM variant runs in a child process (a wrong libLLVM can abort the process that loads it), else
    falls back to scalar_spectral and says why.

The LLVM library
    Dr.Jit loads libLLVM itself when its LLVM backend starts: the file named by ``DRJIT_LIBLLVM_PATH`` in
    the process environment, else whatever it finds in the usual places.  Dr.Jit offers no call to give
    it the path (its C API sets the LLVM target, threads and block size only), and a libLLVM loaded
    beforehand with :mod:`ctypes` is not picked up.  So this module writes no environment variable: the
    launcher sets ``DRJIT_LIBLLVM_PATH`` (the README commands and the Dockerfile do), the settings hand
    its value over as :attr:`~service.scenes3d.config.Scene3DConfig.llvm_path`, and the probe child
    inherits this process's environment unchanged, so it loads exactly the library Dr.Jit will load
    here.  The child reports the library it mapped; where that is not the configured one, the service
    falls back to scalar_spectral rather than trust a library nobody checked.
"""

from __future__ import annotations

import glob
import os
import re
import subprocess
import sys
import threading
from dataclasses import dataclass
from types import ModuleType

from service.scenes3d.config import current

__all__ = [
    "LLVM_VARIANT",
    "MI_LOCK",
    "SCALAR_VARIANT",
    "WAVELENGTHS_PER_RAY",
    "Renderer",
    "active_mitsuba",
    "batch_rays",
    "find_llvm19",
    "renderer",
    "scalar_max_rays",
]

LLVM_VARIANT = "llvm_ad_spectral"
SCALAR_VARIANT = "scalar_spectral"
#: wavelengths each ray carries in Mitsuba's spectral variants
WAVELENGTHS_PER_RAY = 4
#: smallest batch, rays
MIN_BATCH_RAYS = 1024


@dataclass(frozen=True)
class Renderer:
    """Which Mitsuba variant serves 3-D scenes, and why (``llvm_path``: the libLLVM it runs on, or None)."""

    variant: str
    reason: str
    llvm_path: str | None
    version: str

    @property
    def public_reason(self) -> str:
        """:attr:`reason` without library file names or paths (what responses may say)."""
        return re.sub(r"\S*lib[A-Za-z0-9_+-]*\.so[0-9.]*\S*", "libLLVM", self.reason)


_RENDERER: Renderer | None = None
_RENDERER_LOCK = threading.Lock()
MI_LOCK = threading.RLock()  # Mitsuba and Dr.Jit calls, one at a time (Dr.Jit threads inside each)

_LLVM_GLOBS = (
    "/usr/lib/*/libLLVM.so.19*",
    "/usr/lib/*/libLLVM-19.so*",
    "/usr/lib/llvm-19/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM.so.19*",
    "/usr/lib64/libLLVM-19.so*",
    "/usr/local/lib/libLLVM*19*.so*",
)

_NOT_FOUND = (
    "fallback: no libLLVM 19 found (install libllvm19 and set DRJIT_LIBLLVM_PATH); scalar_spectral is much slower"
)


def find_llvm19(path: str | None = None) -> str | None:
    """Path of a libLLVM 19 shared library: ``path`` (the configured ``DRJIT_LIBLLVM_PATH``) if given and it
    exists, else the first found in the usual places; None when there is none."""
    if path:
        return path if os.path.exists(path) else None
    for pattern in _LLVM_GLOBS:
        hits = sorted(glob.glob(pattern))
        if hits:
            return hits[0]
    return None


_PROBE = """\
import mitsuba as mi, drjit as dr
mi.set_variant("llvm_ad_spectral")
x = dr.arange(mi.Float, 100)
print("OK", dr.sum(x * x))
try:
    with open("/proc/self/maps") as fh:
        libs = sorted({line.split()[-1] for line in fh if "libLLVM" in line})
except OSError:
    libs = []
print("LIB", *libs)
"""


def _probe_llvm() -> tuple[bool, str, str | None]:
    """Run the LLVM variant in a child process with this process's environment (a wrong libLLVM can abort
    the process); (it ran, why not, the libLLVM the child mapped: None where that cannot be seen)."""
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=180)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"LLVM probe failed ({type(exc).__name__})", None
    lines = r.stdout.splitlines()
    if r.returncode == 0 and any(line.startswith("OK") for line in lines):
        libs = [line.split()[1:] for line in lines if line.startswith("LIB")]
        loaded = libs[0][0] if libs and libs[0] else None
        return True, "", loaded
    tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or [f"exit status {r.returncode}"]
    return False, f"{LLVM_VARIANT} unavailable: {tail[0][:200]}", None


def _select() -> tuple[str, str, str | None]:
    """(variant, reason, libLLVM path) from the configuration (see the module docs)."""
    cfg = current()
    if cfg.variant == SCALAR_VARIANT:
        return SCALAR_VARIANT, "SENSORIUM_MITSUBA_VARIANT=scalar_spectral", None
    if cfg.variant not in ("auto", LLVM_VARIANT):
        raise RuntimeError(f"Mitsuba variant {cfg.variant!r}: use auto, llvm_ad_spectral or scalar_spectral")
    path = find_llvm19(cfg.llvm_path)
    if path is None:
        return SCALAR_VARIANT, _NOT_FOUND, None
    if cfg.variant == LLVM_VARIANT:
        return LLVM_VARIANT, "SENSORIUM_MITSUBA_VARIANT=llvm_ad_spectral", path
    ok, why, loaded = _probe_llvm()
    if not ok:
        return SCALAR_VARIANT, "fallback: " + why, None
    if cfg.llvm_path and loaded and os.path.realpath(loaded) != os.path.realpath(cfg.llvm_path):
        return (
            SCALAR_VARIANT,
            f"fallback: Dr.Jit loads {os.path.basename(loaded)}, not the configured "
            f"{os.path.basename(cfg.llvm_path)} (DRJIT_LIBLLVM_PATH must be set in the service's environment)",
            None,
        )
    return LLVM_VARIANT, f"LLVM {os.path.basename(loaded or path)} loaded", loaded or path


def renderer() -> Renderer:
    """The variant serving 3-D scenes, selected on the first call and kept for the process: ``llvm_ad_spectral``
    where a libLLVM 19 loads (checked in a child process), else ``scalar_spectral``; the configured
    ``variant`` (``SENSORIUM_MITSUBA_VARIANT``) = scalar_spectral | llvm_ad_spectral forces one."""
    global _RENDERER
    with _RENDERER_LOCK:
        if _RENDERER is not None:
            return _RENDERER
        variant, reason, path = _select()
        # Mitsuba is an optional heavy dependency: imported only when a 3-D scene needs the renderer
        import mitsuba as mi  # noqa: PLC0415

        with MI_LOCK:
            mi.set_variant(variant)
        _RENDERER = Renderer(variant, reason, path if variant == LLVM_VARIANT else None, str(mi.__version__))
        return _RENDERER


def active_mitsuba() -> ModuleType:
    """The mitsuba module with the service's variant active."""
    r = renderer()
    # Mitsuba is an optional heavy dependency (already imported by renderer())
    import mitsuba as mi  # noqa: PLC0415

    if mi.variant() != r.variant:
        mi.set_variant(r.variant)
    return mi


def batch_rays() -> int:
    """Rays per Mitsuba call (fixed: the kernel is compiled once per scene and batch shape)."""
    return max(MIN_BATCH_RAYS, current().batch_rays)


def scalar_max_rays() -> int:
    """Most rays one request may trace in the scalar fallback (about 17 µs each)."""
    return current().scalar_max_rays
