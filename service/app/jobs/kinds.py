"""The request kinds a job can run: the same request models, cost checks, functions and encoders as the
synchronous endpoints, so a job's result is byte-identical to the synchronous answer.

``preflight(kind, request, limits)`` validates a request and checks its cost (raising the same
:class:`~service.engine.errors.InputError` / :class:`~service.engine.errors.LimitError` as the synchronous
path, before anything is queued) and returns its cost in Monte Carlo samples (0 where the kind has no
sample count); ``run_kind`` computes the result and ``encode_result`` writes it as JSON, OpenEXR or PNG.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sensor_models.spec import CharacterizationRequest
from service.app import sampling as sampling_app
from service.app.build import build_ccd
from service.app.capture import capture, check_scene_kind
from service.app.characterize import characterization, characterization_cost
from service.app.codecs import encode
from service.app.display import display
from service.app.images import image_code_values
from service.app.integration import check_cost
from service.app.requests import AliasingRequest, CaptureRequest, DisplayRequest, MosaicRequest, PatternRequest
from service.app.retina import check_cone_count, mosaic
from service.app.validation import validated
from service.engine.errors import InputError
from service.engine.limits import Limits

__all__ = ["KINDS", "Kind", "canonical_hash", "encode_result", "preflight", "run_kind", "summary_of"]


def _encode_typed(result: Any, fmt: str) -> bytes:
    return encode(result, fmt)


def _encode_own(result: Any, fmt: str) -> bytes:
    return result.to_png() if fmt == "png" else result.to_json()


@dataclass(frozen=True)
class Kind:
    """One request kind: its request model, its function, the formats its result is written in."""

    name: str
    model: type
    run: Callable[..., Any]
    formats: tuple[str, ...]
    encoder: Callable[[Any, str], bytes]
    takes_format: bool = True


KINDS: dict[str, Kind] = {
    "capture": Kind("capture", CaptureRequest, capture, ("json", "exr", "png"), _encode_typed),
    "display": Kind("display", DisplayRequest, display, ("json", "exr", "png"), _encode_typed),
    "characterize": Kind(
        "characterize", CharacterizationRequest, characterization, ("json", "png"), _encode_own, takes_format=False
    ),
    "mosaic": Kind("mosaic", MosaicRequest, mosaic, ("json", "png"), _encode_own),
    "pattern": Kind("pattern", PatternRequest, sampling_app.pattern, ("json", "png"), _encode_own),
    "aliasing": Kind("aliasing", AliasingRequest, sampling_app.aliasing, ("json", "png"), _encode_own),
}


def kind_of(name: str) -> Kind:
    try:
        return KINDS[name]
    except KeyError:
        raise InputError("kind", f"unknown job kind {name!r}; expected one of {', '.join(KINDS)}") from None


def canonical(kind: str, request: Any) -> dict:
    """The validated request with its defaults filled in, as JSON-able data (the canonical form)."""
    k = kind_of(kind)
    req = validated(k.model, request)
    return req.model_dump(mode="json")


def canonical_hash(kind: str, canonical_request: dict) -> str:
    """SHA-256 of the kind and the canonical request (sorted keys): equal for identical requests and seeds."""
    text = json.dumps({"kind": kind, "request": canonical_request}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def preflight(kind: str, request: Any, limits: Limits, field_prefix: str = "request") -> tuple[dict, int]:
    """Validate and cost-check a request as the synchronous endpoint does, before it is queued.

    Returns ``(canonical request, cost in samples)``.  Errors name the field under ``field_prefix``.
    """
    try:
        return _preflight(kind, request, limits)
    except InputError as exc:
        if field_prefix and exc.field != "kind":
            exc.field = f"{field_prefix}.{exc.field}"
            exc.args = (exc.field, exc.message)
        raise


def _samples(sampling, photosites: int) -> int:
    if sampling.method == "exact":
        return 0
    spp = sampling.samples_per_pixel
    if getattr(sampling, "target_rel_error", None):
        spp = max(spp, sampling.max_samples_per_pixel)
    return int(photosites) * int(spp)


def _preflight(kind: str, request: Any, limits: Limits) -> tuple[dict, int]:
    k = kind_of(kind)
    req = validated(k.model, request)
    cost = 0
    if kind == "capture":
        if req.sensor.kind == "retina":
            cones = int(check_cone_count(req.sensor, limits))
            cost = _samples(req.sampling, cones)
        else:
            sensor = build_ccd(req.sensor)
            n_sites = sensor.rows * sensor.columns
            check_cost(n_sites, req.sampling, limits, "sensor.rows", n_sites, None)
            cost = _samples(req.sampling, n_sites)
            check_scene_kind(req, n_sites)  # the synchronous path's 3-D and camera checks
    elif kind == "display":
        h, w = image_code_values(req.image, limits).shape[:2]
        s, margin = req.oversampling, req.margin_pixels
        n_out = (h + 2 * margin) * s * (w + 2 * margin) * s
        check_cost(n_out * (1 + len(req.time_slices_s)), req.sampling, limits, "oversampling", n_out, None)
        cost = _samples(req.sampling, n_out * (1 + len(req.time_slices_s)))
    elif kind == "mosaic":
        check_cone_count(req, limits)
    elif kind == "characterize":
        cost = characterization_cost(req, limits)  # pixel-frames simulated
    elif kind == "pattern":
        cost = sampling_app.pattern_cost(req, limits)  # points
    return req.model_dump(mode="json"), cost


def run_kind(kind: str, request: dict, limits: Limits) -> Any:
    """Compute a request of ``kind`` (a canonical request dict) as the synchronous endpoint does."""
    k = kind_of(kind)
    if k.takes_format:
        return k.run(request, limits, output_format=None)
    return k.run(request, limits)


def encode_result(kind: str, result: Any, fmt: str) -> bytes:
    k = kind_of(kind)
    if fmt not in k.formats:
        raise InputError("format", f"a {kind} result is written as {', '.join(k.formats)}, not {fmt!r}")
    return k.encoder(result, fmt)


def summary_of(kind: str, result: Any) -> dict:
    """The summary figures of a result for a sweep's table: mean, estimated RMSE, saturation fraction, timing
    (each None where the kind has none)."""
    out: dict[str, Any] = {"mean": None, "estimated_rmse": None, "saturation_fraction": None, "timing_s": None}
    mean = getattr(result, "mean", None)
    if isinstance(mean, np.ndarray) and mean.size:
        out["mean"] = float(np.nanmean(mean))
        out["estimated_rmse"] = result.estimated_rmse
        out["units"] = getattr(result, "units", None)
        out["saturation_fraction"] = _saturation(result)
    t = getattr(result, "timing_s", None)
    out["timing_s"] = float(t) if t is not None else None
    return out


def _saturation(result: Any) -> float | None:
    """Fraction of photosites at the clip level for DN (2^bits − 1) and collected electrons (full well)."""
    quantity = getattr(result, "quantity", None)
    req = getattr(result, "request", None) or {}
    if quantity not in ("dn", "collected_electrons") or req.get("sensor", {}).get("kind") != "ccd":
        return None
    sensor = build_ccd(validated(CaptureRequest, req).sensor)
    clip = float(sensor.max_dn) if quantity == "dn" else float(sensor.full_well_e)
    return float(np.mean(np.asarray(result.mean) >= clip))
