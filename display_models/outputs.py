"""What a displayed image returns besides its CIE XYZ: the output grid, the display's spectral basis and the
coefficients of it per output cell, the spectral radiance at asked wavelengths and instantaneous XYZ images
at asked times — and how they are laid out in JSON and OpenEXR.

Spectral channels follow the spectral OpenEXR layout of Fichet et al. (2021): ``S0.<λ>nm`` with ``,`` as
the decimal separator and the ``spectralLayoutVersion`` / ``emissiveUnits`` attributes, so readers of that
layout (e.g. ``colour.io.read_spectral_image_Fichet2021``) find them.  colour-science's writer is not used
because it writes a file holding a spectral image alone; ours holds XYZ, error and basis layers beside it.

References
----------
Fichet, A., Pacanowski, R. & Wilkie, A. (2021). An OpenEXR layout for spectral images. *Journal of
Computer Graphics Techniques*, 10(3), 1–18. http://jcgt.org/published/0010/03/01/
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from display_models.build import visual_angles_deg
from display_models.colour_model import Basis
from display_models.emission import DisplayModel

__all__ = ["DisplayOutputs", "output_grid_description", "spectral_exr_name"]


def spectral_exr_name(wavelength_nm: float) -> str:
    """``550nm`` / ``550,5nm``: the spectral OpenEXR band name (Fichet et al. 2021; ',' decimal separator)."""
    txt = f"{wavelength_nm:.6f}".rstrip("0").rstrip(".")
    return txt.replace(".", ",") + "nm"


def output_grid_description(
    model: DisplayModel, oversampling: int, rows: int, columns: int, viewing_distance_m: float | None
) -> dict[str, Any]:
    """Cell size (m), the centres' x and y range (m, panel centre, x right, y up) and, with a viewing
    distance, the visual angles of the cell centres (degrees) and pixels per degree on axis."""
    cell = model.pitch_m / oversampling
    xc = (np.arange(columns) - 0.5 * (columns - 1)) * cell
    yc = (0.5 * (rows - 1) - np.arange(rows)) * cell
    grid: dict[str, Any] = {
        "cell_m": cell,
        "x_m": [float(xc[0]), float(xc[-1])],
        "y_m": [float(yc[0]), float(yc[-1])],
        "origin": "panel centre, x right, y up; rows top first",
    }
    if viewing_distance_m is not None:
        d = viewing_distance_m
        grid.update(
            {
                "viewing_distance_m": d,
                "x_deg": visual_angles_deg(xc, d),
                "y_deg": visual_angles_deg(yc, d),
                "pixels_per_degree_on_axis": float(1.0 / np.degrees(2 * np.arctan(model.pitch_m / (2 * d)))),
            }
        )
    return grid


@dataclass
class DisplayOutputs:
    """The display model's outputs of one displayed image.

    Attributes
    ----------
    temporal : str
        What the main image averages over (one frame period).
    grid : dict
        :func:`output_grid_description`.
    basis : Basis
        The spectral basis B_k (primaries at full drive, plus ambient), W·sr⁻¹·m⁻²·nm⁻¹ per unit coefficient.
    coefficients : ndarray (rows, columns, K)
        Frame-averaged basis coefficients per output cell (1).
    spectral_wavelengths_nm : ndarray (L,)
        Wavelengths (nm) of ``spectral_radiance``; empty when none were asked for.
    time_slices : list of (t_s, xyz)
        Instantaneous CIE XYZ images (rows, columns, 3), cd/m², at t_s seconds from the start of frame 0.
    """

    temporal: str
    grid: dict[str, Any]
    basis: Basis
    coefficients: np.ndarray
    spectral_wavelengths_nm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    time_slices: list[tuple[float, np.ndarray]] = field(default_factory=list)

    @property
    def white_luminance_cd_m2(self) -> float:
        """Luminance (cd/m²) of the display's white at full drive."""
        return float(self.basis.white_luminance_cd_m2)

    def basis_wavelengths_nm(self) -> np.ndarray:
        return np.unique(np.concatenate([b.wavelengths_nm for b in self.basis.spectra]))

    def spectral_radiance(self) -> np.ndarray:
        """(rows, columns, L) frame-averaged spectral radiance, W·sr⁻¹·m⁻²·nm⁻¹, at the asked wavelengths."""
        result: np.ndarray = self.coefficients @ self.basis.sample(self.spectral_wavelengths_nm)
        return result

    def json_fields(self) -> dict[str, Any]:
        lam_b = self.basis_wavelengths_nm()
        out: dict[str, Any] = {
            "temporal": self.temporal,
            "grid": self.grid,
            "basis": {
                "names": list(self.basis.names),
                "wavelengths_nm": lam_b,
                "spectral_radiance": self.basis.sample(lam_b),
                "units": "W·sr⁻¹·m⁻²·nm⁻¹ per unit coefficient (primaries at full drive)",
            },
            "basis_coefficients": self.coefficients,
            "time_slices": [
                {"t_s": ts, "temporal": f"instantaneous at t = {ts:g} s", "luminance": xyz[..., 1], "xyz": xyz}
                for ts, xyz in self.time_slices
            ],
        }
        if self.spectral_wavelengths_nm.size:
            out["spectral_radiance"] = {
                "wavelengths_nm": self.spectral_wavelengths_nm,
                "values": self.spectral_radiance(),
                "units": "W·sr⁻¹·m⁻²·nm⁻¹ (time-averaged over a frame)",
            }
        return out

    def exr_channels(self) -> dict[str, np.ndarray]:
        out = {f"coef.{nm}": self.coefficients[..., k] for k, nm in enumerate(self.basis.names)}
        if self.spectral_wavelengths_nm.size:
            spec_rad = self.spectral_radiance()
            for j, wl in enumerate(self.spectral_wavelengths_nm):
                out["S0." + spectral_exr_name(wl)] = spec_rad[..., j]
        for i, (_, xyz) in enumerate(self.time_slices):
            for k, nm in enumerate("XYZ"):
                out[f"slice{i}.{nm}"] = xyz[..., k]
        return out

    def exr_header(self) -> dict[str, str]:
        lam_b = self.basis_wavelengths_nm()
        head = {
            "basis": json.dumps(
                {
                    "names": list(self.basis.names),
                    "wavelengths_nm": lam_b.tolist(),
                    "spectral_radiance": self.basis.sample(lam_b).tolist(),
                },
                separators=(",", ":"),
            ),
            "temporal": self.temporal,
        }
        if self.spectral_wavelengths_nm.size:
            head["spectralLayoutVersion"] = "1.0"
            head["polarisationHandedness"] = "right"
            head["emissiveUnits"] = "W.m^-2.sr^-1"  # per nm: a spectral density sampled at each band
        if self.time_slices:
            head["time_slices_s"] = json.dumps([float(ts) for ts, _ in self.time_slices])
        return head
