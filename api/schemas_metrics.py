"""Response schemas of the image-quality metrics (POST /v1/analysis/sfr, /snr, /color_checker), for OpenAPI and
clients; the bodies are written by :mod:`service.app.metrics`."""

from __future__ import annotations

from pydantic import BaseModel, Field

__all__ = ["ColorCheckerResponse", "SFRResponse", "SNRResponse"]


class Curve(BaseModel):
    distance_px: list[float] = Field(description="distance from the edge along its normal, pixels")
    values: list[float]


class MTFCurve(BaseModel):
    frequencies_cycles_per_pixel: list[float]
    frequencies_cycles_per_mm: list[float] | None = Field(None, description="on the sensor, given the pitch")
    values: list[float] = Field(description="MTF (dimensionless, 1 at f = 0)")
    reference: list[float] | None = Field(None, description="closed-form MTF of the capture's box photosites")
    reference_model: str | None = None


class SFRResponse(BaseModel):
    mtf50_cycles_per_pixel: float | None = Field(description="frequency where the MTF falls to 0.5")
    mtf50_cycles_per_mm: float | None = None
    mtf_at_nyquist: float = Field(description="MTF at 0.5 cycles/pixel")
    edge_angle_deg: float = Field(description="edge tilt from the nearest axis, degrees")
    orientation: str = Field(description="vertical or horizontal edge")
    pitch_m: float | None = None
    esf: Curve
    lsf: Curve
    mtf: MTFCurve
    method: str
    notes: list[str] = []
    timing_s: float


class SNRPoint(BaseModel):
    exposure_s: float
    patch: int
    mean_dn: float
    dark_mean_dn: float
    temporal_variance_dn2: float
    dark_temporal_variance_dn2: float
    expected_electrons: float
    snr: float | None = Field(description="(μy − μy.dark) / σy")
    snr_db: float | None
    model_snr: float | None = Field(description="EMVA 1288 linear model")
    below_70_percent_saturation: bool


class PhotonTransfer(BaseModel):
    relation: str
    system_gain_dn_per_e_fit: float | None
    system_gain_dn_per_e_sensor: float
    points_used: int


class SNRResponse(BaseModel):
    points: list[SNRPoint]
    photon_transfer: PhotonTransfer
    model: str
    repeats: int
    timing_s: float


class PatchDeltaE(BaseModel):
    index: int
    name: str
    delta_e2000: float
    true_xyz: list[float]
    rendered_xyz: list[float]
    true_lab: list[float]
    rendered_lab: list[float]
    true_srgb_8bit: list[int]
    rendered_srgb_8bit: list[int]


class ColorCheckerResponse(BaseModel):
    chart: str
    illuminant: str
    white_luminance_cd_m2: float
    delta_e2000_mean: float
    delta_e2000_median: float
    delta_e2000_max: float
    patches: list[PatchDeltaE]
    pipeline: dict = Field(description="the pipeline's steps and parameters (as plan.pipeline of a capture)")
    truth: str
    timing_s: float
