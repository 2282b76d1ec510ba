"""Response schemas of /v1/sensors (for OpenAPI and clients).  Request schemas are the sensor specs."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from service.app.requests import CCDSensor, CharacterizationRequest

__all__ = [
    "ChannelFigures",
    "ChannelResult",
    "CharacterizationRequest",
    "CharacterizationResponse",
    "DarkSeries",
    "PhotonTransfer",
    "PresetDerived",
    "SensorList",
    "SensorPreset",
]


class PresetDerived(BaseModel):
    effective_fill_factor: float = Field(description="F + ε(1 − F) with a microlens, else F")
    effective_projected_solid_angle_sr: float = Field(
        description="projected solid angle of the collection cone narrowed by the microlens acceptance, sr"
    )
    effective_f_number: float | None = Field(description="f-number of that cone (null: hemisphere)")
    dark_current_at_temperature_e_per_s: float = Field(description="dark current at temperature_c, e⁻/s")
    saturation_e: float = Field(
        description="charge where the output clips: min(full well, (2^bits − 1 − offset)/K), e⁻"
    )
    saturation_limited_by: str = Field(description="full_well or adc")
    class_names: list[str] = Field(description="colour-filter classes by index")


class SensorPreset(CCDSensor):
    """A preset: its name, what it stands for, its sources, and every CCDSensor parameter (flat)."""

    model_config = ConfigDict(extra="forbid")

    name: str
    category: str
    description: str
    sources: list[str]
    assumptions: list[str] = Field(description="values not taken from a public source")
    derived: PresetDerived


class SensorList(BaseModel):
    sensors: list[SensorPreset]


class ChannelFigures(BaseModel):
    model_config = ConfigDict(extra="allow")

    quantum_efficiency: float = Field(description="η at the wavelength (photons counted on pitch²)")
    system_gain_dn_per_e: float = Field(description="K, DN/e⁻")
    inverse_system_gain_e_per_dn: float
    responsivity_dn_per_photon: float
    temporal_dark_noise_e: float = Field(description="σd, e⁻")
    temporal_dark_noise_dn: float
    saturation_capacity_e: float = Field(description="μe.sat = η μp.sat at the variance maximum (EMVA), e⁻")
    saturation_capacity_plateau_e: float = Field(description="clip level (μy − μy.dark)/K far beyond saturation, e⁻")
    saturation_irradiation_photons: float = Field(description="μp.sat, photons per pixel")
    snr_max: float
    snr_max_db: float
    absolute_sensitivity_threshold_photons: float = Field(description="μp.min, photons per pixel")
    absolute_sensitivity_threshold_e: float = Field(description="μe.min = √(σd² + 1/4) + 1/2, e⁻")
    dynamic_range: float
    dynamic_range_db: float
    dsnu1288_e: float
    prnu1288_percent: float | None
    dark_current_e_per_s: float | None = Field(description="slope of the dark mean against exposure time / K")
    dark_current_from_variance_e_per_s: float | None
    linearity_error_min_percent: float | None
    linearity_error_max_percent: float | None


class PhotonTransfer(BaseModel):
    mu_p_photons: list[float] = Field(description="mean photons per pixel of each step")
    irradiance_w_m2: list[float]
    mean_dn: list[float] = Field(description="μy per step, DN")
    variance_dn2: list[float] = Field(description="temporal σy² per step (from A − B), DN²")
    dark_mean_dn: float
    dark_variance_dn2: float
    fit_indices: list[int] = Field(description="first and last step of the gain fit (≤ 70 % of saturation)")
    saturation_index: int


class DarkSeries(BaseModel):
    exposure_s: list[float]
    mean_dn: list[float]
    variance_dn2: list[float]


class ChannelResult(BaseModel):
    channel: str
    wavelength_nm: float
    pixels: int
    figures: ChannelFigures
    built_with: dict[str, float | None] = Field(description="the sensor's own parameters in EMVA 1288 terms")
    relative_error: dict[str, float] = Field(description="(measured − built)/built")
    photon_transfer: PhotonTransfer
    dark_series: DarkSeries


class CharacterizationResponse(BaseModel):
    standard: str
    sensor: dict
    conditions: dict
    channels: list[ChannelResult]
    notes: list[str]
