"""Response schemas of captures, displays, cone mosaics, errors and health (for OpenAPI and clients).

Request schemas are the application layer's specs (:mod:`service.app.requests`), re-exported here.  The
routers return the bytes the application layer encoded; these models document them.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from service.app.requests import CaptureRequest, DisplayRequest, MosaicRequest

__all__ = [
    "CaptureRequest",
    "CaptureResponse",
    "DimensionModel",
    "DisplayRequest",
    "DisplayResponse",
    "ErrorResponse",
    "FieldError",
    "HealthResponse",
    "MosaicCones",
    "MosaicRequest",
    "MosaicResponse",
    "MosaicSpectrum",
    "PlanModel",
]


class DimensionModel(BaseModel):
    status: str = Field(description="sampled, exact or dropped")
    reason: str


class PlanModel(BaseModel):
    dimensions: dict[str, DimensionModel] = Field(description="area, direction, time, wavelength: status and reason")
    sampled_dimensions: list[str] = Field(description="the dimensions actually sampled")
    samples_used: dict[str, float] = Field(description="mean, max and total samples per photosite")
    samples_per_pixel: int
    sampler: str | None
    replicates: int = Field(description="independent replicates the standard error comes from")
    method: str = Field(description="exact, monte_carlo or adaptive")
    planner: bool
    error_model: str
    error_degrees_of_freedom: dict[str, float] | None = Field(
        None,
        description="min, median and max over photosites of the degrees of freedom of std_error "
        "(|mean − truth|/std_error follows Student's t with them); null where there is no error estimate",
    )
    notes: list[str] = []


class CaptureResponse(BaseModel):
    kind: str = "capture"
    shape: list[int] = Field(description="[rows, columns]")
    quantity: str
    units: str
    mean: list[list[float]] | list[list[list[float]]] | None = Field(
        None,
        description="rows (top first) of the estimate, in `units` (CCD); each entry a list of 3 colour "
        "components for `output_quantity` rendered",
    )
    std_error: list[list[float | None]] | list[list[list[float | None]]] | None = Field(
        None, description="standard error of `mean`, same shape and units; null where unknown (CCD)"
    )
    cones: dict | None = Field(None, description="retina: x_m, y_m, type, aperture_diameter_m, excitation, std_error")
    plan: PlanModel
    timing_s: float = Field(description="wall time of the simulation, seconds")
    timings_s: dict[str, float]
    estimated_rmse: float | None = Field(description="sqrt(mean std_error²), in `units`")


class DisplayResponse(BaseModel):
    kind: str = "display"
    shape: list[int] = Field(description="[rows, columns] of the oversampled output grid")
    quantity: str = "luminance"
    units: str
    luminance: list[list[float]] = Field(description="cd/m², time-averaged over a frame, rows top first")
    std_error: list[list[float | None]]
    xyz: list[list[list[float]]] = Field(description="CIE 1931 XYZ in cd/m² per output sample")
    xyz_units: str
    temporal: str | None = Field(None, description="what the main output averages over (one frame period)")
    basis: dict | None = Field(
        None,
        description="names, wavelengths_nm and spectral_radiance (W·sr⁻¹·m⁻²·nm⁻¹) "
        "of the display's basis spectra (primaries, ambient)",
    )
    basis_coefficients: list | None = Field(None, description="rows × columns × K coefficients: L(λ) = Σ c_k B_k(λ)")
    spectral_radiance: dict | None = Field(None, description="spectral radiance at spectral_wavelengths_nm")
    time_slices: list | None = Field(None, description="instantaneous images at time_slices_s")
    grid: dict | None = Field(
        None, description="output cell size and positions (metres; degrees with a viewing distance)"
    )
    plan: PlanModel
    timing_s: float
    timings_s: dict[str, float]
    estimated_rmse: float | None


class MosaicCones(BaseModel):
    x_m: list[float] = Field(description="cone centres, metres on the retina")
    y_m: list[float] = Field(description="cone centres, metres on the retina")
    type: list[str] = Field(description="L, M or S")
    aperture_diameter_m: list[float] = Field(description="metres")


class MosaicSpectrum(BaseModel):
    frequencies_cycles_per_mm: list[float] = Field(description="ring radii, cycles per mm on the retina")
    radial_mean: list[float] = Field(description="mean periodogram of the cone positions per ring (ring 0 = DC)")
    f_max: int = Field(description="highest frequency, cycles per mosaic extent")
    extent_mm: float = Field(description="side of the square the positions were mapped into, mm on the retina")


class MosaicResponse(BaseModel):
    count: int = Field(description="cones in the mosaic")
    L: int
    M: int
    S: int
    cones: MosaicCones
    spectrum: MosaicSpectrum


class FieldError(BaseModel):
    field: str = Field(description="dotted path of the offending field, e.g. sensor.rows")
    message: str


class ErrorResponse(BaseModel):
    """Every error's body (4xx and 5xx)."""

    error: str = Field(
        description="invalid_request (400, 422), too_large (413), http_error (404, 405), not_found (404: no such "
        "job), not_ready (409), result_gone (410), service_busy or stopped (503, with Retry-After) or "
        "internal_error (500)"
    )
    detail: list[FieldError] = Field(min_length=1, description="what is wrong, one item per field (at most 20)")
    omitted: int | None = Field(None, ge=1, description="items left out of detail (only present when some were)")


class HealthResponse(BaseModel):
    status: Literal["ok"]
    version: str | None = Field(None, description="the service's version (only with SENSORIUM_EXPOSE_VERSIONS)")
    mitsuba_version: str | None = Field(None, description="Mitsuba's version (only with SENSORIUM_EXPOSE_VERSIONS)")
    slots: dict[str, int] | None = Field(None, description="synchronous simulation slots: total and in use")
    jobs: dict[str, Any] | None = Field(
        None, description="the job cluster once started: state, scheduler, workers, queued and running jobs"
    )
