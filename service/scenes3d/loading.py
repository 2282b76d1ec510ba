"""Loading a checked scene description into Mitsuba, caching it, and tracing batches of rays through it.

:func:`load` converts a checked canonical description (:mod:`service.scenes3d.checking`) to Mitsuba's
``load_dict`` form (transforms as ``ScalarTransform4f``, asset references as the service's own file
paths) and loads it in the selected variant (:mod:`service.scenes3d.renderer`); Mitsuba's error
messages are returned without source locations or host paths.  Loaded scenes are cached by the SHA-256
of their canonical description and variant (LRU, ``cache_scenes`` of the configuration).

:meth:`LoadedScene.trace` asks Mitsuba's integrator for the spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹) along
world rays (origins in metres, unit directions, 4 wavelengths in nm each):
``scene.integrator().sample(scene, sampler, ray)`` (Mitsuba 3: Jakob, W. et al. (2022), *Mitsuba 3
renderer*, https://mitsuba-renderer.org).  In ``llvm_ad_spectral`` rays go in batches of a fixed size
B (``batch_rays`` of the configuration), padded with inactive lanes, so Dr.Jit compiles the kernel once
per scene and batch shape (Jakob, W., Speierer, S., Roussel, N., Nimier-David, M., Vicini, D., Zeltner,
T., Nicolet, B., Crespo, M., Leroy, V. & Zhang, Z. (2022), "Dr.Jit: A Just-In-Time Compiler for
Differentiable Rendering", ACM Transactions on Graphics 41(4), https://doi.org/10.1145/3528223.3530099).
Batches are canonical: ray g goes to lane g mod B of batch g div B and its random stream is seeded from
its own seed, so results do not depend on how the caller tiles the rays.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np

from service.engine.errors import InputError
from service.scenes3d import assets
from service.scenes3d.checking import Checked
from service.scenes3d.config import current
from service.scenes3d.plugins import ASSET_FORMATS
from service.scenes3d.renderer import MI_LOCK, SCALAR_VARIANT, WAVELENGTHS_PER_RAY, active_mitsuba, batch_rays, renderer
from service.scenes3d.transforms import transform_matrix

__all__ = ["LoadedScene", "canonical_key", "load", "to_mitsuba"]


def to_mitsuba(mi: ModuleType, node, resolved: dict):
    """A canonical description (or part of one) in Mitsuba's ``load_dict`` form; ``resolved`` maps asset
    references to their file paths."""
    if isinstance(node, dict):
        t = node.get("type")
        if t == "transform":
            return mi.ScalarTransform4f(transform_matrix(node).tolist())
        if t == "spectrum" and isinstance(node.get("value"), list):
            return {"type": "spectrum", "value": [(float(a), float(b)) for a, b in node["value"]]}
        out = {}
        for k, v in node.items():
            if k == "filename" and isinstance(v, str):
                out[k] = resolved[v]
            else:
                out[k] = to_mitsuba(mi, v, resolved)
        return out
    if isinstance(node, list):
        return [to_mitsuba(mi, v, resolved) for v in node]
    return node


def _sanitize(msg: str, resolved: dict) -> str:
    """Mitsuba's message without source locations or host paths (asset paths become their ids)."""
    for ref, path in resolved.items():
        msg = msg.replace(path, ref).replace(os.path.basename(path), ref)
    msg = re.sub(r"\[[A-Za-z0-9_]+\.(cpp|h|py):\d+\]\s*", "", msg)
    msg = re.sub(r"(?<![\w:])(/[^\s\"'/]+)+/", "", msg)  # directories of any remaining absolute path
    return msg.strip()[:2000]


@dataclass
class LoadedScene:
    """A Mitsuba scene loaded once and shared by the requests that describe it."""

    key: str
    scene: Any  # mitsuba.Scene
    variant: str
    emitters: int
    load_s: float
    checked: Checked
    peaks: dict = field(default_factory=dict)  # camera origin -> probed peak radiance

    def trace(self, origins, directions, wavelengths, ray_ids, seeds) -> tuple[np.ndarray, int, int]:
        """Radiance (N, 4) in W·sr⁻¹·m⁻²·nm⁻¹ along N world rays at 4 wavelengths each (nm).

        ``ray_ids`` (N,) uint64 canonical ray indices choose the batch (id div B) and lane (id mod B);
        ``seeds`` (N,) uint32 seed each lane's random stream.  Returns (radiance, Mitsuba calls, rays with
        non-finite radiance — rare numerical failures of a path — which are returned as 0).
        """
        n = len(origins)
        out = np.zeros((n, WAVELENGTHS_PER_RAY))
        calls = 0
        if n == 0:
            return out, 0, 0
        with MI_LOCK:
            mi = active_mitsuba()
            integ = self.scene.integrator()
            sampler = mi.load_dict({"type": "independent"})
            if self.variant == SCALAR_VARIANT:
                o, d, w, s = origins.tolist(), directions.tolist(), wavelengths.tolist(), seeds.tolist()
                for i in range(n):
                    sampler.seed(int(s[i]))
                    ray = mi.Ray3f(mi.Point3f(*o[i]), mi.Vector3f(*d[i]), 0.0, mi.Spectrum(*w[i]))
                    L, _, _ = integ.sample(self.scene, sampler, ray)
                    out[i] = np.asarray(L, dtype=np.float64).reshape(-1)[:WAVELENGTHS_PER_RAY]
                calls = n
            else:
                B = batch_rays()
                chunk = ray_ids // np.uint64(B)
                lane = (ray_ids % np.uint64(B)).astype(np.int64)
                order = np.argsort(chunk, kind="stable")
                bounds = np.flatnonzero(np.diff(chunk[order])) + 1
                for sel in np.split(order, bounds):
                    ln = lane[sel]
                    buf = _Batch(B)
                    buf.fill(ln, origins[sel], directions[sel], wavelengths[sel], seeds[sel])
                    sampler.seed(mi.UInt32(buf.seed), B)
                    ray = mi.Ray3f(
                        mi.Point3f(*(mi.Float(buf.o[j]) for j in range(3))),
                        mi.Vector3f(*(mi.Float(buf.d[j]) for j in range(3))),
                        0.0,
                        mi.Spectrum(*(mi.Float(buf.w[j]) for j in range(WAVELENGTHS_PER_RAY))),
                    )
                    L, _, _ = integ.sample(self.scene, sampler, ray, None, mi.Bool(buf.active))
                    out[sel] = np.asarray(L, dtype=np.float64)[:, ln].T
                    calls += 1
        bad = ~np.isfinite(out)
        n_bad = int(bad.any(axis=1).sum())
        if n_bad:
            out[bad] = 0.0
        return out, calls, n_bad


def _aligned(shape, dtype) -> np.ndarray:
    """A zeroed array on a 64-byte boundary (Dr.Jit specialises kernels on the alignment of the memory it
    maps: unaligned numpy buffers would recompile the kernel on every call)."""
    dtype = np.dtype(dtype)
    nbytes = int(np.prod(shape)) * dtype.itemsize
    raw = np.zeros(nbytes + 64, dtype=np.uint8)
    off = (-raw.ctypes.data) % 64
    return raw[off : off + nbytes].view(dtype).reshape(shape)


class _Batch:
    """Fixed-size, 64-byte-aligned input arrays of one Mitsuba call (inactive lanes padded)."""

    def __init__(self, B: int):
        self.o = _aligned((3, B), np.float32)
        self.d = _aligned((3, B), np.float32)
        self.d[2] = 1.0
        self.w = _aligned((WAVELENGTHS_PER_RAY, B), np.float32)
        self.w[:] = 550.0
        self.seed = _aligned((B,), np.uint32)
        self.active = _aligned((B,), np.bool_)

    def fill(self, lanes, o, d, w, s):
        self.o[:, lanes] = o.T
        self.d[:, lanes] = d.T
        self.w[:, lanes] = w.T
        self.seed[lanes] = s
        self.active[lanes] = True


_CACHE: OrderedDict[str, LoadedScene] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def canonical_key(desc: dict, variant: str) -> str:
    """SHA-256 (hex) of the canonical JSON of a description and the variant it is loaded in."""
    text = json.dumps({"scene": desc, "variant": variant}, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def load(checked: Checked, field: str) -> tuple[LoadedScene, bool]:
    """The loaded scene of a checked description (cached by the hash of its canonical form); (scene, hit)."""
    r = renderer()
    key = canonical_key(checked.desc, r.variant)
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit, True
    resolved = {}
    for ref, uses in checked.assets.items():
        for where, plugin in uses:
            resolved[ref] = assets.resolve(ref, where, ASSET_FORMATS.get(plugin))
    t0 = time.perf_counter()
    with MI_LOCK:
        mi = active_mitsuba()
        try:
            scene = mi.load_dict(to_mitsuba(mi, checked.desc, resolved))
        except Exception as exc:  # noqa: BLE001 - Mitsuba raises RuntimeError/TypeError/ValueError on bad scenes
            msg = _sanitize(str(exc), resolved)
            m = re.search(r'dictionary node "([^"]+)"', msg)
            where = f"{field}.{m.group(1)}" if m and field.endswith("scene_dict") else field
            raise InputError(where, f"Mitsuba could not load the scene: {msg}") from None
        emitters = len(scene.emitters())
    loaded = LoadedScene(
        key=key, scene=scene, variant=r.variant, emitters=emitters, load_s=time.perf_counter() - t0, checked=checked
    )
    with _CACHE_LOCK:
        _CACHE[key] = loaded
        while len(_CACHE) > max(1, current().cache_scenes):
            _CACHE.popitem(last=False)
    return loaded, False
