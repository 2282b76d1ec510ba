"""Request specification of the retina (cone mosaic) sensor (validated, unit-carrying).

The mosaic follows Curcio et al. (1990) and ISETBio's defaults (Cottaris et al. 2019); the eye's blur is
the Airy pattern of the pupil or Westheimer's (1986) point spread; drift is a random walk of diffusion
constant D (Kuang et al. 2012).  See :mod:`sensor_models.retina`.

References
----------
Curcio, C. A., Sloan, K. R., Kalina, R. E. & Hendrickson, A. E. (1990). Human photoreceptor topography.
*Journal of Comparative Neurology*, 292(4), 497–523. https://doi.org/10.1002/cne.902920402

Cottaris, N. P., Jiang, H., Ding, X., Wandell, B. A. & Brainard, D. H. (2019). A computational-observer
model of spatial contrast sensitivity: effects of wave-front-based optics, cone-mosaic structure, and
inference engine. *Journal of Vision*, 19(4):8, 1–27. https://doi.org/10.1167/19.4.8

Westheimer, G. (1986). The eye as an optical instrument. In K. R. Boff, L. Kaufman & J. P. Thomas (Eds.),
*Handbook of Perception and Human Performance*, Vol. 1, ch. 4. Wiley.

Kuang, X., Poletti, M., Victor, J. D. & Rucci, M. (2012). Temporal encoding of spatial information
during active visual fixation. *Current Biology*, 22(6), 510–514. https://doi.org/10.1016/j.cub.2012.01.050

Stockman, A. & Sharpe, L. T. (2000). The spectral sensitivities of the middle- and long-wavelength-
sensitive cones derived from measurements in observers of known genotype. *Vision Research*, 40(13),
1711–1737. https://doi.org/10.1016/S0042-6989(00)00021-3
"""

from __future__ import annotations

from typing import Literal, Self

from pydantic import Field, model_validator

from .retina import MAX_ECC_DEG, MIN_FIELD_DEG
from .spec import Spec

__all__ = ["DensityTable", "Microsaccade", "PigmentSpec", "RetinaSensor"]


class Microsaccade(Spec):
    """A step of the gaze at a time."""

    time_s: float = Field(ge=0.0, le=10.0, description="seconds from the start of integration")
    amplitude_arcmin: float = Field(ge=0.0, le=120.0, description="arcmin")
    direction_deg: float = Field(0.0, ge=-360.0, le=360.0, description="degrees counter-clockwise from +x")


class DensityTable(Spec):
    """A spectrum table (nm, values)."""

    wavelengths_nm: list[float] = Field(min_length=2, max_length=10000)
    values: list[float] = Field(min_length=2, max_length=10000)

    @model_validator(mode="after")
    def _check(self) -> Self:
        if len(self.values) != len(self.wavelengths_nm):
            raise ValueError("values and wavelengths_nm must have the same length")
        if any(b <= a for a, b in zip(self.wavelengths_nm, self.wavelengths_nm[1:])):
            raise ValueError("wavelengths_nm must be strictly increasing")
        if min(self.values) < 0:
            raise ValueError("values must be non-negative")
        return self


class PigmentSpec(Spec):
    """Cone sensitivities from photopigment absorbance, lens and macular densities (instead of fundamentals)."""

    absorbance_l: DensityTable
    absorbance_m: DensityTable
    absorbance_s: DensityTable
    lens_density: DensityTable = Field(description="lens optical density spectrum")
    macular_density: DensityTable = Field(description="macular pigment optical density spectrum at the fovea")
    optical_density: tuple[float, float, float] = Field((0.5, 0.5, 0.4), description="peak photopigment OD, L, M, S")
    macular_falloff_deg: float = Field(
        1.5, ge=0.0, le=30.0, description="e-folding eccentricity of the macular pigment"
    )


class RetinaSensor(Spec):
    """A hexagonal cone mosaic of the human retina, with the eye's optics."""

    kind: Literal["retina"]
    field_deg: tuple[float, float] = Field((1.0, 1.0), description="field width, height in degrees of visual angle")
    center_ecc_deg: tuple[float, float] = Field((0.0, 0.0), description="field centre (x, y), degrees from the fovea")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="mosaic seed (positions and cone types)")
    lm_ratio: float = Field(2.0, gt=0.0, le=100.0, description="L:M cone ratio (ISETBio default 0.6:0.3)")
    s_fraction: float = Field(0.07, ge=0.0, le=0.3, description="fraction of S cones outside the S-free zone")
    s_free_diameter_deg: float = Field(0.3, ge=0.0, le=5.0, description="central S-cone-free zone, degrees")
    jitter_fovea: float = Field(0.03, ge=0.0, le=0.5, description="positional jitter σ / local spacing at the fovea")
    jitter_periphery: float = Field(
        0.25, ge=0.0, le=0.5, description="positional jitter σ / local spacing beyond 0.3 mm"
    )
    aperture: Literal["gaussian", "disk"] = Field("gaussian", description="cone aperture profile")
    aperture_ratio: float = Field(0.7, gt=0.0, le=1.0, description="aperture diameter / local cone spacing")
    integration_time_s: float = Field(0.05, gt=0.0, le=10.0, description="cone integration time, seconds")
    pupil_diameter_m: float = Field(3e-3, ge=1e-3, le=9e-3, description="eye pupil diameter, metres")
    scene_distance_m: float = Field(
        1.0, gt=0.05, le=1e6, description="distance of the (flat) scene, metres; the eye is focused on it"
    )
    eye_psf: Literal["none", "diffraction", "westheimer"] = Field(
        "none", description="optics blur: none, the Airy pattern of the pupil, or Westheimer's (1986) PSF"
    )
    drift_diffusion_arcmin2_s: float = Field(
        0.0,
        ge=0.0,
        le=1e4,
        description="fixational drift diffusion constant D, arcmin²/s "
        "(order 20 measured by Kuang et al. 2012; 0 = steady)",
    )
    microsaccades: list[Microsaccade] = Field(default_factory=list, max_length=20)
    eccentricity_dependent_spectra: bool = Field(
        True, description="blend 2° → 10° cone fundamentals with eccentricity (macular pigment falls)"
    )
    pigments: PigmentSpec | None = Field(None, description="build sensitivities from absorbance and densities")

    @model_validator(mode="after")
    def _range(self) -> Self:
        (w, h), (cx, cy) = self.field_deg, self.center_ecc_deg
        if not (MIN_FIELD_DEG <= w <= 2 * MAX_ECC_DEG and MIN_FIELD_DEG <= h <= 2 * MAX_ECC_DEG):
            raise ValueError(f"field_deg must lie between {MIN_FIELD_DEG}° (a few cones) and {2 * MAX_ECC_DEG}°")
        far = max(abs(cx) + w / 2, abs(cy) + h / 2)
        if far > MAX_ECC_DEG:
            raise ValueError(f"the field reaches {far:g}° eccentricity; the supported range is ±{MAX_ECC_DEG}°")
        return self
