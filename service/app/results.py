"""Typed results, one per request kind, each with its JSON, OpenEXR and PNG encoders.

Every array is in the units its result names; ``std_error`` is the Monte Carlo standard error of
``mean`` (same units), 0 where the plan integrated every dimension exactly and NaN where it is unknown
(one replicate).  The JSON layout of each type is described in ``docs/api.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from display_models.colour_model import rgb_to_xyz_matrix
from display_models.outputs import DisplayOutputs
from sensor_models.retina_output import cone_channels, cone_table, mosaic_picture
from service.app import codecs

__all__ = ["CaptureResult", "DisplayResult", "Result", "RetinaCaptureResult"]


@dataclass
class Result:
    """What every simulated image shares: the primary quantity with its error, the plan, timing, request.

    Attributes
    ----------
    quantity : str
        Name of the primary quantity (``mean``).
    units : str
        Absolute units of ``mean`` and ``std_error``.
    mean, std_error : ndarray (rows, columns)
    plan : dict
        What was sampled, what was exact and why (see ``docs/plan.md``).
    timing_s : float
        Wall time of the simulation, seconds.
    request : dict
        The validated request (defaults filled in).
    timings_s : dict
        Wall time of each stage, seconds.
    """

    kind: ClassVar[str] = "capture"

    quantity: str
    units: str
    mean: np.ndarray
    std_error: np.ndarray
    plan: dict
    timing_s: float
    request: dict
    timings_s: dict = field(default_factory=dict)

    @property
    def estimated_rmse(self) -> float | None:
        """sqrt(mean(std_error²)) over all values, in ``units``; None where unknown."""
        se = np.asarray(self.std_error, dtype=np.float64)
        if se.size == 0 or np.all(np.isnan(se)):
            return None
        return float(np.sqrt(np.nanmean(se * se)))

    @property
    def shape(self) -> list[int]:
        return list(self.mean.shape[:2])

    # ------------------------------------------------------------ JSON
    def json_arrays(self) -> dict[str, Any]:
        """The type's own arrays in the JSON body (between ``units`` and ``plan``)."""
        return {"mean": codecs.rows(self.mean), "std_error": codecs.rows(self.std_error)}

    def json_body(self) -> dict[str, Any]:
        """The JSON body: kind, shape, quantity, units, the type's arrays, plan, timings, estimated RMSE."""
        return {
            "kind": self.kind,
            "shape": self.shape,
            "quantity": self.quantity,
            "units": self.units,
            **self.json_arrays(),
            "plan": self.plan,
            "timing_s": self.timing_s,
            "timings_s": self.timings_s,
            "estimated_rmse": self.estimated_rmse,
        }

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body())

    # ------------------------------------------------------------ OpenEXR
    def exr_channels(self) -> dict[str, np.ndarray]:
        """Named channels (written as float32)."""
        return {"mean": self.mean, "std_error": self.std_error}

    def exr_header(self) -> dict[str, str]:
        """String attributes: kind, quantity, units, the request, the plan and the estimated RMSE."""
        return {
            "sensorium_kind": self.kind,
            "quantity": self.quantity,
            "units": self.units,
            "request": json.dumps(self.request, separators=(",", ":")),
            "plan": json.dumps(self.plan, separators=(",", ":")),
            "estimated_rmse": repr(self.estimated_rmse),
        }

    def to_exr(self) -> bytes:
        return codecs.exr_bytes(self.exr_channels(), self.exr_header())

    # ------------------------------------------------------------ PNG
    def preview_linear(self) -> np.ndarray:
        """Linear [0, 1] preview: (v − lo)/(hi − lo) with lo = min(0, min v), hi = max v (hi = lo + 1 for a
        constant image of zeros or a non-finite maximum)."""
        v = np.asarray(self.mean, dtype=np.float64)
        lo = min(0.0, float(v.min()))
        hi = float(v.max())
        if not math.isfinite(hi) or hi <= lo:
            hi = lo + 1.0
        return (v - lo) / (hi - lo)

    def to_png(self) -> bytes:
        """8-bit sRGB-encoded preview (see :meth:`preview_linear`)."""
        return codecs.png_bytes(codecs.srgb_encode(self.preview_linear()))


@dataclass
class CaptureResult(Result):
    """A capture by a CCD: ``mean`` and ``std_error`` are (rows, columns) images in ``units``."""


@dataclass
class RetinaCaptureResult(Result):
    """A capture by a cone mosaic: ``mean`` and ``std_error`` are per cone (N,); ``cones`` holds the cone
    positions ``x_m``, ``y_m`` (m on the retina), ``type`` (0 = L, 1 = M, 2 = S) and
    ``aperture_diameter_m``."""

    cones: dict[str, np.ndarray] = field(default_factory=dict)

    def json_arrays(self) -> dict[str, Any]:
        return {"cones": cone_table(self.cones, self.mean, self.std_error)}

    def exr_channels(self) -> dict[str, np.ndarray]:
        return cone_channels(self.cones, self.mean, self.std_error)

    def to_png(self) -> bytes:
        """The mosaic: each cone's aperture coloured by type and shaded by its excitation."""
        return codecs.png_bytes(codecs.srgb_encode(mosaic_picture(self.cones, self.mean)))


@dataclass
class DisplayResult(Result):
    """A displayed image on the oversampled output grid: ``mean`` is the luminance (cd/m²), ``xyz`` the CIE
    1931 XYZ (cd/m², Y = luminance) with ``xyz_std_error``, ``outputs`` the display model's further outputs
    (grid, spectral basis and coefficients, spectral radiance, time slices)."""

    kind: ClassVar[str] = "display"
    xyz_units: ClassVar[str] = "cd/m² (CIE 1931 XYZ, Y = luminance; time-averaged over a frame)"

    xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    xyz_std_error: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    outputs: DisplayOutputs | None = None

    def json_arrays(self) -> dict[str, Any]:
        body = {
            "luminance": codecs.rows(self.mean),
            "std_error": codecs.rows(self.std_error),
            "xyz": codecs.rows(self.xyz),
            "xyz_units": self.xyz_units,
        }
        if self.outputs is not None:
            body.update(codecs.jsonable(self.outputs.json_fields()))
        return body

    def exr_channels(self) -> dict[str, np.ndarray]:
        out = {"X": self.xyz[..., 0], "Y": self.xyz[..., 1], "Z": self.xyz[..., 2], "Y_std_error": self.std_error}
        if self.outputs is not None:
            out.update(self.outputs.exr_channels())
        return out

    def exr_header(self) -> dict[str, str]:
        head = {**super().exr_header(), "xyz_units": self.xyz_units}
        if self.outputs is not None:
            head.update(self.outputs.exr_header())
        return head

    def preview_linear(self) -> np.ndarray:
        """XYZ → linear sRGB divided by the display's white luminance."""
        peak = (
            self.outputs.white_luminance_cd_m2
            if self.outputs is not None
            else self.request["display"]["peak_luminance_cd_m2"]
        )
        return self.xyz @ np.linalg.inv(rgb_to_xyz_matrix("sRGB")).T / peak
