"""Display models and emitted-light scenes from request specs (display_models.spec).

Used by service.app.display (``prefix = "display"``) and by service.app.build.build_scene for a display
scene (``prefix = "scene.display"``).  Bad values raise service.engine.errors.InputError naming the field.

The construction follows the display model of Farrell et al. (2008): spectral primaries scaled to the
peak luminance, a transfer curve (EOTF) per channel, and a spatial model of the pixel.

References
----------
Farrell, J. E., Ng, G., Ding, X., Larson, K. & Wandell, B. A. (2008). A display simulation toolbox for
image quality evaluation. *Journal of Display Technology*, 4(2), 262–270.
https://doi.org/10.1109/JDT.2008.918819
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypedDict

import numpy as np

from service.engine.errors import InputError
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.spectra import Spectrum

from . import colour_model as cm
from .crt import CRT
from .emission import DisplayEmission, DisplayModel
from .ideal import FilterDisplay
from .sample_and_hold import SampleAndHold
from .spec import DisplayCommon, DisplayScene, DisplaySpec, ImageSpec
from .subpixel import SubpixelPanel

__all__ = [
    "build_basis",
    "build_emission",
    "build_model",
    "build_scene",
    "linear_drives",
    "output_grid",
    "visual_angles_deg",
]


def build_basis(spec: DisplayCommon, prefix: str = "display") -> cm.Basis:
    """Spectral basis (absolute primaries, plus ambient) of a display spec."""
    ambient = None
    if spec.ambient is not None:
        a = spec.ambient
        refl: float | Spectrum
        if isinstance(a.reflectance, (int, float)):
            refl = a.reflectance
        else:
            refl = Spectrum(np.asarray(a.reflectance.wavelengths_nm), np.asarray(a.reflectance.values))
        try:
            ambient = cm.ambient_reflection(a.illuminant, a.illuminance_lux, refl)
        except ValueError as exc:
            raise InputError(prefix + ".ambient.illuminant", str(exc)) from None
    prim = spec.primaries
    try:
        if isinstance(prim, str):
            return cm.display_basis(prim, spec.peak_luminance_cd_m2, ambient)
        spd = tuple(
            Spectrum(np.asarray(prim.wavelengths_nm), np.asarray(getattr(prim, c)), name=f"table [{c}]")
            for c in ("red", "green", "blue")
        )
        return cm.display_basis(spd, None if prim.absolute else spec.peak_luminance_cd_m2, ambient, name="table")
    except ValueError as exc:
        raise InputError(prefix + ".primaries", str(exc)) from None


def linear_drives(code: np.ndarray, image_spec: ImageSpec, spec: DisplayCommon, basis: cm.Basis) -> np.ndarray:
    """Relative linear drives (H, W, 3) from code values in [0, 1]: the display's EOTF and black level."""
    peak = basis.white_luminance_cd_m2
    if image_spec.encoding == "linear":
        return cm.eotf(code, "linear", peak_cd_m2=peak, black_cd_m2=spec.black_level_cd_m2)
    return cm.eotf(code, spec.eotf, peak_cd_m2=peak, black_cd_m2=spec.black_level_cd_m2, gamma=spec.gamma)


class _ModelCommon(TypedDict):
    rows: int
    columns: int
    pitch_m: float
    basis: cm.Basis
    refresh_hz: float


def build_model(spec: DisplaySpec, rows: int, columns: int, basis: cm.Basis, prefix: str = "display") -> DisplayModel:
    """The display model of a spec for an image of rows × columns pixels."""
    # what every display model takes: the panel size, pitch (m), spectral basis and refresh rate (Hz)
    common: _ModelCommon = {
        "rows": rows,
        "columns": columns,
        "pitch_m": spec.pitch_m,
        "basis": basis,
        "refresh_hz": spec.refresh_hz,
    }
    try:
        if spec.kind == "sample_and_hold":
            return SampleAndHold(
                **common,
                fill_factor=spec.fill_factor,
                strobe_duty=spec.strobe_duty,
            )
        if spec.kind == "crt":
            return CRT(
                **common,
                spot_sigma_x=spec.spot_sigma_x,
                spot_sigma_y=spec.spot_sigma_y,
                mask_kind=spec.mask,
                mask_pitch_m=spec.mask_pitch_m,
                mask_open_fraction=spec.mask_open_fraction,
                mask_offset_m=spec.mask_offset_m,
                phosphor_decay_s=spec.phosphor_decay_s,
                vertical_blanking=spec.vertical_blanking,
                horizontal_blanking=spec.horizontal_blanking,
            )
        if spec.kind == "subpixel":
            return SubpixelPanel(
                **common,
                layout=spec.layout,
                aperture=spec.aperture,
                strobe_duty=spec.strobe_duty,
            )
    except ValueError as exc:
        raise InputError(prefix, str(exc)) from None
    try:
        return FilterDisplay(
            **common,
            filter_name=spec.filter,
            filter_params=dict(spec.filter_params),
            clip_negative=spec.clip_negative,
            strobe_duty=spec.strobe_duty,
        )
    except ValueError as exc:
        raise InputError(prefix + ".filter_params", str(exc)) from None


def build_emission(
    spec: DisplaySpec,
    image_spec: ImageSpec,
    code: np.ndarray,
    *,
    motion: Sequence[float] = (0.0, 0.0),
    tracking: Sequence[float] = (0.0, 0.0),
    prefix: str = "display",
) -> DisplayEmission:
    """The time-varying emitted light of ``spec`` showing code values ``code`` (H, W, 3) in [0, 1]."""
    basis = build_basis(spec, prefix)
    model = build_model(spec, code.shape[0], code.shape[1], basis, prefix)
    drives = linear_drives(code, image_spec, spec, basis)
    return DisplayEmission(
        model, drives, motion_px_s=tuple(motion), tracking_px_s=tuple(tracking), ambient=basis.K == 4
    )


def build_scene(scene_spec: DisplayScene, code: np.ndarray) -> DisplayEmission:
    """A display scene (``scene.kind = "display"``) showing code values ``code`` (H, W, 3) in [0, 1], the
    decoded ``scene_spec.image``."""
    em = build_emission(
        scene_spec.display,
        scene_spec.image,
        code,
        motion=scene_spec.motion_px_per_s,
        tracking=scene_spec.tracking_px_per_s,
        prefix="scene.display",
    )
    if scene_spec.temporal == "frame_average":
        if em.moving or em.tracked:
            raise InputError("scene.temporal", "frame_average needs no content motion or tracking (use time_varying)")
        return em.frame_average()
    return em


def output_grid(model: DisplayModel, oversampling: int, margin_pixels: int = 0) -> GridPhotosites:
    """An ideal output-grid 'sensor': ``oversampling`` box cells per display pixel along each axis, covering
    the panel and a margin of ``margin_pixels`` display pixels on every side (centred on the panel)."""
    p = model.pitch_m / oversampling
    rows = (model.rows + 2 * margin_pixels) * oversampling
    cols = (model.columns + 2 * margin_pixels) * oversampling
    return GridPhotosites(rows, cols, p, p, BoxAperture(p, p))


def visual_angles_deg(centres_m: np.ndarray, distance_m: float) -> np.ndarray:
    """Visual angle (degrees) of display-plane positions seen from ``distance_m`` on the panel's axis."""
    return np.degrees(np.arctan2(np.asarray(centres_m, dtype=np.float64), distance_m))
