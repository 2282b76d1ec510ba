"""Cost limits: how much work one request may ask for, checked before anything large is allocated.

The values come from the application's settings (:class:`service.app.settings.Settings`, which reads
them once from ``SENSORIUM_<FIELD>`` environment variables); the engine only reads them.  A request
over a limit is refused with :class:`service.engine.errors.LimitError` (HTTP 413, RFC 9110 §15.5.14).

References
----------
Fielding, R., Nottingham, M. & Reschke, J. (Eds.) (2022). HTTP Semantics. RFC 9110, Internet Engineering
Task Force. https://doi.org/10.17487/RFC9110
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["Limits"]


class Limits(BaseModel):
    """Cost limits checked before anything large is allocated (all counts are dimensionless integers)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_photosites: int = Field(
        4096 * 4096, ge=1, description="Most photosites (output samples) in one capture or displayed image."
    )
    max_samples: int = Field(
        2**27, ge=1, description="Most Monte Carlo samples (photosites × samples per photosite) in one request."
    )
    max_json_values: int = Field(
        1024 * 1024, ge=1, description="Most numbers per array in a JSON response (use format=exr beyond)."
    )
    max_display_pixels: int = Field(2048 * 2048, ge=1, description="Most input pixels in a displayed image.")
    max_scene_image_values: int = Field(
        16384 * 16384,
        ge=1,
        description="Most values (pixels × channels) of an image scene (its box integrals are streamed in bands).",
    )
    max_samples_per_pixel: int = Field(65536, ge=1, description="Most samples per photosite.")
    max_cones: int = Field(
        1_000_000, ge=1, description="Most cones in a retina mosaic (estimated from the density before generating it)."
    )
    tile_samples: int = Field(
        2**19,
        ge=1,
        description=(
            "Most Monte Carlo samples one worker draws and evaluates at once (a photosite's samples are split over "
            "several steps if needed), so working memory per worker is bounded by about 250 bytes × "
            "max(tile_samples, samples per replicate)."
        ),
    )
    workers: int = Field(2, ge=1, description="Threads the integrator runs tiles on.")
    compiled_kernels: bool = Field(
        True,
        description=(
            "Integrate with the compiled numba kernels (service.engine.kernels) where they apply (box photosites, "
            "an analytic scene with its motion, flicker and spectrum; contact, pinhole or thin-lens optics without "
            "diffraction; area, pupil, time and wavelength sampled as planned); false: always the numpy reference "
            "path. Both give the same bytes."
        ),
    )
    max_pattern_points: int = Field(
        1 << 20, ge=1, description="Most points in one sampling pattern (POST /v1/sampling/patterns)."
    )
    max_pattern_work: int = Field(
        1 << 23,
        ge=1,
        description="Most work of one Poisson-disk pattern, in points of the 'cells' generator (about 1 µs each; "
        "the other generators cost more per point: service.engine.poisson.COST_PER_POINT).",
    )
    max_spectrum_terms: int = Field(
        1 << 28, ge=1, description="Most terms N·(2·f_max + 1)² of one pattern's periodogram (a non-uniform DFT)."
    )
    max_analysis_pixels: int = Field(
        1 << 22, ge=1, description="Most pixels of the fine grid of one aliasing analysis (output grid × refinement)."
    )
