"""Sample patterns, reconstruction filters and aliasing: validate, bound the cost, call
:mod:`service.engine.analysis` and return a typed result.

Lengths of patterns are in units of the unit square's side, of filters in samples; frequencies of patterns
in cycles per unit length, of filters in cycles per sample (Nyquist 0.5).  A zone plate's chirp rate ``k``
is given in rad/m² with the sample spacing ``pitch_m`` (metres) and converted to rad/sample².
"""

from __future__ import annotations

import math
from typing import Any

from service.app.requests import AliasingRequest, PatternRequest
from service.app.results import AliasingResult, FilterListResult, FilterResult, PatternResult
from service.app.settings import get_settings
from service.app.validation import validated
from service.engine import analysis, poisson
from service.engine.errors import LimitError
from service.engine.limits import Limits

__all__ = ["aliasing", "filter_description", "filter_list", "pattern", "pattern_cost"]


def pattern(request, limits: Limits | None = None, output_format: str | None = None) -> PatternResult:
    """One pattern of a sampler over the unit square (:class:`service.app.requests.PatternRequest` or a
    dict) and its radially averaged periodogram up to ``f_max`` cycles per unit length.

    ``output_format`` "json" also refuses (LimitError naming ``count``) points beyond
    ``limits.max_json_values`` coordinates when they are to be included.
    """
    limits = limits or get_settings()
    req = validated(PatternRequest, request)
    if req.sampler == "poisson_disk":
        _check_poisson_cost(req, limits)
    pat = analysis.sampling_pattern(
        req.sampler,
        req.seed,
        count=req.count,
        grid=req.grid,
        method=req.method,
        radius=req.radius,
        limits=limits,
    )
    spectrum = analysis.power_spectrum(pat.points, req.f_max, limits=limits)
    n = len(pat.points)
    if output_format == "json" and req.include_points and 2 * n > limits.max_json_values:
        raise LimitError(
            "count",
            f"{2 * n} coordinates exceed the JSON limit of {limits.max_json_values}; "
            "set include_points false or use format=png",
        )
    return PatternResult(pat, spectrum, include_points=req.include_points)


def pattern_cost(request, limits: Limits) -> int:
    """Validate a pattern request and check what its limits allow before anything is generated: the number
    of points (``limits.max_pattern_points``, LimitError naming count, grid or radius) and a Poisson-disk
    set's work (``limits.max_pattern_work``).  Returns the (expected) number of points."""
    req = validated(PatternRequest, request)
    if req.sampler == "poisson_disk":
        _check_poisson_cost(req, limits)
    field, n = _requested_points(req)
    if n > limits.max_pattern_points:
        raise LimitError(field, f"about {n:.0f} points exceed the limit of {limits.max_pattern_points}")
    return int(n)


def _requested_points(req: PatternRequest) -> tuple[str, float]:
    """(the field that sets it, the expected number of points) of a pattern request: ``count``, ``grid`` or
    ``radius`` (a Poisson-disk radius r gives about 4·packing fraction/(π r²) points in the unit square)."""
    if req.radius is not None:
        field, n = "radius", 4.0 * poisson.PACKING_FRACTION[req.method] / (math.pi * req.radius**2)
    elif req.count is not None:
        field, n = "count", float(req.count)
    else:
        assert req.grid is not None  # exactly one of count, grid and radius
        field, n = "grid", float(req.grid[0]) * float(req.grid[1])
    return field, n


def _check_poisson_cost(req: PatternRequest, limits: Limits) -> None:
    """Refuse (LimitError naming count, grid or radius) a Poisson-disk set whose estimated work
    (:func:`service.engine.poisson.work_units`) exceeds ``limits.max_pattern_work``, before generating it."""
    field, n = _requested_points(req)
    work = poisson.work_units(req.method, n)
    if work > limits.max_pattern_work:
        raise LimitError(
            field,
            f"a {req.method} Poisson-disk set of about {n:.0f} points costs about {work:.3g} work units, over the "
            f"limit of {limits.max_pattern_work} (SENSORIUM_MAX_PATTERN_WORK); use method cells or fewer points",
        )


def filter_list() -> FilterListResult:
    """Every reconstruction filter with its default parameters (lengths in samples), and the accepted
    [min, max] of each parameter."""
    return FilterListResult(analysis.filter_defaults(), dict(analysis.PARAM_RANGES))


def filter_description(name: str, params: dict[str, float] | None = None, **control: Any) -> FilterResult:
    """The filter ``name`` with ``params`` (lengths in samples) on a grid: ``control`` may set ``points``
    (positions, default 201), ``frequencies`` (default 101) and ``f_max`` (cycles per sample, default 2)
    (:func:`service.engine.analysis.describe_filter`)."""
    return FilterResult(analysis.describe_filter(name, params or {}, **control))


def aliasing(request, limits: Limits | None = None, output_format: str | None = None) -> AliasingResult:
    """Sample the zone plate of an :class:`service.app.requests.AliasingRequest` (or a dict) on
    ``sample_grid``, reconstruct it on ``output_grid`` with ``filter``, and split the error against the
    ideally band-limited zone plate into prealiasing, postaliasing and passband parts.

    ``output_format`` "json" with ``images`` refuses (LimitError naming ``output_grid``, before anything is
    computed) images of more than ``limits.max_json_values`` values.
    """
    limits = limits or get_settings()
    req = validated(AliasingRequest, request)
    zp = req.zone_plate
    k = None if zp.k is None else zp.k * zp.pitch_m**2  # rad/m² → rad/sample²
    mx, my = req.output_grid
    if req.images and output_format == "json" and mx * my > limits.max_json_values:
        raise LimitError(
            "output_grid",
            f"{mx}×{my} values per image exceed the JSON limit of {limits.max_json_values}; "
            "set images false or use format=png",
        )
    res = analysis.zone_plate_aliasing(
        req.sample_grid,
        req.output_grid,
        k=k,
        relative_frequency=zp.relative_frequency,
        filter_name=req.filter.name,
        filter_params=req.filter.params,
        amplitude=zp.amplitude,
        limits=limits,
    )
    return AliasingResult(res, include_images=req.images)
