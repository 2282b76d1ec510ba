"""Request and response models of the sampling, filter and analysis endpoints.

Requests refuse unknown fields and NaN/Inf (like the engine's specs); every length is in units
stated in the field's description.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from service.engine.poisson import METHODS
from service.engine.samplers import SAMPLER_NAMES


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# ---------------------------------------------------------------- patterns
class PatternRequest(_Spec):
    """One sample pattern over the unit square and its periodogram."""

    sampler: Literal[SAMPLER_NAMES] = Field("jittered", description="sampler name")
    grid: tuple[int, int] | None = Field(
        None, description="[n_x, n_y] strata (grid, jittered, multijittered); other samplers: N = n_x·n_y points"
    )
    count: int | None = Field(None, ge=1, description="number of points (poisson_disk: a target, the set is maximal)")
    radius: float | None = Field(None, gt=0.0, description="poisson_disk only: minimum distance, units of the side")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="random seed")
    method: Literal[METHODS] = Field(
        "cells", description="poisson_disk generator: cells (default), parallel, bridson or dart"
    )
    f_max: int | None = Field(
        None,
        ge=1,
        description="highest frequency of the periodogram, cycles per unit "
        "length (default ⌈2√N⌉ = 4 × the mean-spacing Nyquist)",
    )
    include_points: bool = Field(True, description="return the points (set false for the spectrum only)")

    @model_validator(mode="after")
    def _one_size(self):
        if sum(v is not None for v in (self.grid, self.count, self.radius)) != 1:
            raise ValueError("give exactly one of grid, count and radius")
        return self


class SpectrumModel(BaseModel):
    frequencies: list[float] = Field(description="ring radii, cycles per unit length")
    frequencies_nyquist: list[float] = Field(description="ring radii / (√N/2), the mean-spacing Nyquist frequency")
    radial_mean: list[float] = Field(description="mean periodogram |Σ exp(−2πi f·x)|²/N per ring (ring 0 = DC = N)")
    ring_counts: list[int]
    f_max: int


class PatternResponse(BaseModel):
    sampler: str
    count: int
    seed: int
    grid: list[int] | None
    radius: float | None = Field(description="Poisson-disk minimum distance, units of the side")
    method: str | None
    points: list[list[float]] | None = Field(description="[x, y] in the unit square (x right, y up)")
    spectrum: SpectrumModel
    notes: list[str]


# ---------------------------------------------------------------- filters
class FilterSummary(BaseModel):
    name: str
    parameters: dict[str, float | None] = Field(description="defaults; lengths in samples")
    fixed_parameters: bool
    radius: float = Field(description="support radius, samples")
    frequency_response_method: str
    warnings: list[str]


class FilterList(BaseModel):
    filters: list[FilterSummary]
    parameter_ranges: dict[str, list[float]] = Field(description="accepted [min, max] of each parameter")


class FilterDescription(BaseModel):
    name: str
    parameters: dict[str, float | None]
    radius: float = Field(description="samples")
    integral: float = Field(description="∫h(x)dx by quadrature (1 for a normalised filter)")
    x: list[float] = Field(description="positions, samples")
    values: list[float] = Field(description="h(x), 1/samples")
    frequencies: list[float] = Field(description="cycles per sample (Nyquist 0.5)")
    response: list[float] = Field(description="H(f), dimensionless (H(0) = 1)")
    response_at_nyquist: float
    frequency_response_method: str
    warnings: list[str]
    units: dict[str, str]


# ---------------------------------------------------------------- aliasing
class ZonePlateSpec(_Spec):
    """sin(k((x − c_x)² + (y − c_y)²)) centred on the sample grid; exactly one of k and relative_frequency."""

    k: float | None = Field(None, ge=0.0, le=1e16, description="chirp rate, rad/m² (with pitch_m)")
    pitch_m: float = Field(5e-6, gt=0.0, le=1.0, description="sample spacing, metres (converts k to rad/sample²)")
    relative_frequency: float | None = Field(
        None,
        ge=0.0,
        le=64.0,
        description="local frequency at the middle of the nearer edge, in units of the sampling Nyquist frequency",
    )
    amplitude: float = Field(1.0, ge=-1e12, le=1e12, description="signal units")

    @model_validator(mode="after")
    def _one(self):
        if (self.k is None) == (self.relative_frequency is None):
            raise ValueError("give exactly one of k and relative_frequency")
        return self


class FilterSpec(_Spec):
    name: str = Field("kaiser_sinc", description="a name of GET /v1/filters")
    params: dict[str, float] = Field(default_factory=dict, description="filter parameters (lengths in samples)")


class AliasingRequest(_Spec):
    zone_plate: ZonePlateSpec = Field(default_factory=lambda: ZonePlateSpec(relative_frequency=2.0))
    sample_grid: tuple[int, int] = Field((128, 128), description="[n_x, n_y] samples")
    output_grid: tuple[int, int] = Field((512, 512), description="[M_x, M_y] reconstruction points (integer multiple)")
    filter: FilterSpec = Field(default_factory=lambda: FilterSpec(name="kaiser_sinc", params={"half_width": 15.0}))
    images: bool = Field(True, description="return the images as JSON arrays")


class AliasingResponse(BaseModel):
    energies: dict[str, float] = Field(
        description="mean squares over the output grid, signal units²: total_error = "
        "prealiasing + postaliasing + blur + cross"
    )
    sample_grid: list[int]
    output_grid: list[int]
    filter: dict
    notes: list[str]
    images: dict[str, list[list[float]]] | None = Field(
        description="reference, reconstruction, error, prealiasing, postaliasing, blur (output grid, rows top "
        "first) and samples (sample grid)"
    )
