"""Response schemas of the sampling, filter and analysis endpoints (for OpenAPI and clients).

Request schemas are the application layer's specs (:mod:`service.app.requests`), re-exported here; they
refuse unknown fields and NaN/Inf, and every length is in units stated in the field's description.
"""

from __future__ import annotations

from pydantic import BaseModel, Field

from service.app.requests import AliasingRequest, FilterSpec, PatternRequest, ZonePlateSpec

__all__ = [
    "AliasingRequest",
    "AliasingResponse",
    "FilterDescription",
    "FilterList",
    "FilterSpec",
    "FilterSummary",
    "PatternRequest",
    "PatternResponse",
    "SpectrumModel",
    "ZonePlateSpec",
]


# ---------------------------------------------------------------- patterns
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
