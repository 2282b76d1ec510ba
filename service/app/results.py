"""Typed results, one per request kind, each with its encoders beside it: ``to_json`` always, ``to_png``
where the request kind offers a figure or preview, ``to_exr`` for simulated images.

Simulated images (:class:`Result`: captures, retina captures, displays): every array is in the units its
result names; ``std_error`` is the Monte Carlo standard error of ``mean`` (same units), 0 where the plan
integrated every dimension exactly and NaN where it is unknown (one replicate).

The other request kinds: sensor presets (:class:`SensorListResult`, :class:`SensorPresetResult`), EMVA 1288
characterizations (:class:`CharacterizationResult`), cone mosaics (:class:`MosaicResult`), sample patterns
(:class:`PatternResult`), reconstruction filters (:class:`FilterListResult`, :class:`FilterResult`) and
aliasing analyses (:class:`AliasingResult`).  Their JSON is UTF-8 (non-ASCII characters unescaped); their
figures are drawn by :mod:`service.app.plots`, which imports matplotlib, so only when a PNG is asked for.

The JSON layout of each type is described in ``docs/api.md``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, BinaryIO, ClassVar

import numpy as np

from display_models.colour_model import rgb_to_xyz_matrix
from display_models.outputs import DisplayOutputs
from sensor_models.retina import ConeMosaic
from sensor_models.retina_output import TYPE_NAMES, cone_channels, cone_table, mosaic_picture
from service.app import codecs
from service.engine.analysis import Aliasing, Pattern, Spectrum
from service.engine.bands import rms

__all__ = [
    "AliasingResult",
    "CaptureResult",
    "CharacterizationResult",
    "DisplayResult",
    "FilterListResult",
    "FilterResult",
    "MosaicResult",
    "PatternResult",
    "Result",
    "RetinaCaptureResult",
    "SensorListResult",
    "SensorPresetResult",
]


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
    std_error_dof : ndarray, optional
        Degrees of freedom of each ``std_error`` (|mean − truth|/std_error ~ Student t with them); None where
        there is no error estimate, or where ``mean`` and ``std_error`` are float32 (a capture for OpenEXR
        output).  The plan's ``error_degrees_of_freedom`` summarises it.
    std_error_rms : float, optional
        :attr:`estimated_rmse` as computed from the float64 errors before they were rounded to float32; None:
        computed from ``std_error``.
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
    std_error_dof: np.ndarray | None = None
    std_error_rms: float | None = None

    @property
    def estimated_rmse(self) -> float | None:
        """sqrt(mean(std_error²)) over the values that are not NaN, in ``units``; None where unknown
        (:func:`service.engine.bands.rms`: squares in float64, summed in chunks of 2²⁰ values)."""
        if self.std_error_rms is not None:
            return self.std_error_rms
        return rms(self.std_error)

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

    def to_exr(self, compression: str = "zip") -> bytes:
        """The OpenEXR file (``compression``: see :func:`service.app.codecs.exr_bytes`)."""
        return codecs.exr_bytes(self.exr_channels(), self.exr_header(), compression)

    def write_exr(self, out: BinaryIO, compression: str = "zip") -> int:
        """The bytes of :meth:`to_exr` written to the seekable binary stream ``out``; returns their count."""
        return codecs.write_exr(out, self.exr_channels(), self.exr_header(), compression)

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


# ==================================================================================== sensor presets
@dataclass
class SensorPresetResult:
    """One sensor preset as listed: name, category, description, sources, assumptions, every CCDSensor
    parameter (flat, in the units its name states) and ``derived`` figures of the CCD it builds."""

    entry: dict[str, Any]

    def json_body(self) -> dict[str, Any]:
        return self.entry

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)


@dataclass
class SensorListResult:
    """Every sensor preset, in the order of :data:`sensor_models.presets.PRESETS`."""

    presets: list[SensorPresetResult]

    def json_body(self) -> dict[str, Any]:
        return {"sensors": [p.json_body() for p in self.presets]}

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)


# ==================================================================================== EMVA 1288
@dataclass
class CharacterizationResult:
    """An EMVA 1288 characterization: ``figures`` is the JSON-ready dict of
    :func:`service.app.characterize.characterize` (NaN already None): standard, sensor, conditions, per
    channel the figures (e⁻, DN, photons per pixel), what the sensor was built with and the photon-transfer
    data, and notes."""

    figures: dict[str, Any]

    def json_body(self) -> dict[str, Any]:
        return self.figures

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)

    def to_png(self) -> bytes:
        """The photon-transfer and SNR curves of every channel."""
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.characterization_figure_png(self.figures)


# ==================================================================================== cone mosaics
@dataclass
class MosaicResult:
    """A cone mosaic on its own: cone positions ``x_m``, ``y_m`` (metres on the retina), types (L, M, S)
    and aperture diameters (metres), with the periodogram of the positions; ``extent_mm`` is the side of
    the unit square the positions were mapped into (mm on the retina), so frequencies in cycles per unit
    divided by it are cycles/mm."""

    mosaic: ConeMosaic
    spectrum: Spectrum
    extent_mm: float

    def json_body(self) -> dict[str, Any]:
        m, spec, span = self.mosaic, self.spectrum, self.extent_mm
        return {
            "count": m.count,
            "L": int((m.types == 0).sum()),
            "M": int((m.types == 1).sum()),
            "S": int((m.types == 2).sum()),
            "cones": {
                "x_m": m.x_m.tolist(),
                "y_m": m.y_m.tolist(),
                "type": [TYPE_NAMES[t] for t in m.types],
                "aperture_diameter_m": m.aperture_diameter_m.tolist(),
            },
            "spectrum": {
                "frequencies_cycles_per_mm": (spec.frequencies / span).tolist(),
                "radial_mean": spec.radial_mean.tolist(),
                "f_max": spec.f_max,
                "extent_mm": span,
            },
        }

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)

    def to_png(self) -> bytes:
        """The mosaic (apertures coloured by type) beside its periodogram and radial mean."""
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.mosaic_figure_png(self.mosaic, self.spectrum, self.extent_mm)


# ==================================================================================== sample patterns
@dataclass
class PatternResult:
    """One sample pattern over the unit square (points [x, y] in units of the side, x right, y up) and its
    radially averaged periodogram (frequencies in cycles per unit length); ``include_points`` false leaves
    the points out of the JSON."""

    pattern: Pattern
    spectrum: Spectrum
    include_points: bool = True

    def json_body(self) -> dict[str, Any]:
        pat, spec = self.pattern, self.spectrum
        return {
            "sampler": pat.sampler,
            "count": len(pat.points),
            "seed": pat.seed,
            "grid": list(pat.grid) if pat.grid else None,
            "radius": pat.radius,
            "method": pat.method,
            "points": pat.points.tolist() if self.include_points else None,
            "spectrum": {
                "frequencies": spec.frequencies.tolist(),
                "frequencies_nyquist": spec.frequencies_nyquist.tolist(),
                "radial_mean": spec.radial_mean.tolist(),
                "ring_counts": spec.ring_counts.tolist(),
                "f_max": spec.f_max,
            },
            "notes": pat.notes,
        }

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)

    def to_png(self) -> bytes:
        """The points, the 2-D periodogram (log scale) and its radial mean."""
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.pattern_figure_png(self.pattern, self.spectrum)


# ==================================================================================== reconstruction filters
@dataclass
class FilterListResult:
    """Every reconstruction filter with its default parameters (lengths in samples), support radius
    (samples), how its frequency response is computed and its warnings; and the accepted [min, max] of
    each parameter."""

    filters: list[dict[str, Any]]
    parameter_ranges: dict[str, tuple[float, float]]

    def json_body(self) -> dict[str, Any]:
        """The documented fields of each filter, parameters and ranges as floats."""
        return {
            "filters": [
                {
                    "name": f["name"],
                    "parameters": {k: None if v is None else float(v) for k, v in f["parameters"].items()},
                    "fixed_parameters": bool(f["fixed_parameters"]),
                    "radius": float(f["radius"]),
                    "frequency_response_method": f["frequency_response_method"],
                    "warnings": list(f["warnings"]),
                }
                for f in self.filters
            ],
            "parameter_ranges": {k: [float(v) for v in r] for k, r in self.parameter_ranges.items()},
        }

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)


@dataclass
class FilterResult:
    """One reconstruction filter on a grid (:func:`service.engine.analysis.describe_filter`): positions
    ``x`` (samples), values h(x) (1/samples), its integral, frequencies (cycles per sample, Nyquist 0.5)
    and the frequency response H(f) (dimensionless), with its parameters, radius and warnings."""

    description: dict[str, Any]

    def json_body(self) -> dict[str, Any]:
        return {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in self.description.items()}

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)

    def to_png(self) -> bytes:
        """h(x) beside H(f)."""
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.filter_figure_png(self.description)


# ==================================================================================== aliasing
@dataclass
class AliasingResult:
    """The aliasing decomposition of a zone plate sampled and reconstructed
    (:class:`service.engine.analysis.Aliasing`): energies are mean squares over the output grid in signal
    units squared, images (rows top first) on the output grid, ``samples`` on the sample grid;
    ``include_images`` false leaves the images out of the JSON."""

    aliasing: Aliasing
    include_images: bool = True

    def json_body(self) -> dict[str, Any]:
        res = self.aliasing
        filt = {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in res.filter.items()}
        return {
            "energies": res.energies,
            "sample_grid": list(res.sample_grid),
            "output_grid": list(res.output_grid),
            "filter": filt,
            "notes": res.notes,
            "images": {name: img.tolist() for name, img in res.images.items()} if self.include_images else None,
        }

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)

    def to_png(self) -> bytes:
        """Reconstruction, band-limited reference, prealiasing, postaliasing and passband error."""
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.aliasing_figure_png(self.aliasing)
