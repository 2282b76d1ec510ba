"""Captures rendered to pictures: ``output_quantity: "rendered"`` (or a ``pipeline`` block) runs the CCD capture
to its raw quantity and then the camera pipeline of :mod:`service.app.pipeline`.

The result (:class:`RenderedCaptureResult`) keeps the raw mosaic beside the picture: JSON carries the linear
picture and its std_error (rows of [R, G, B] or [X, Y, Z]), OpenEXR the linear channels, their std_error and the
raw electrons, PNG the encoded picture; ``plan.pipeline`` lists every step with its parameters.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sensor_models.ccd import CCD
from service.app import codecs
from service.app.pipeline import ColourFit, PipelineSpec, bayer_pattern, fit_colour_correction, render
from service.app.results import CaptureResult
from service.engine.errors import InputError

__all__ = ["RenderedCaptureResult", "colour_fit_for", "pipeline_of", "raw_electrons", "render_capture"]

RENDERED_UNITS = {
    "srgb": "linear sRGB (IEC 61966-2-1 primaries, D65), diffuse white Y = 1",
    "display_p3": "linear Display P3 (P3 primaries, D65), diffuse white Y = 1",
    "xyz": "linear CIE 1931 XYZ, diffuse white Y = 1",
}


def pipeline_of(req) -> PipelineSpec | None:
    """The pipeline a capture request asks for (None: no rendering).  A ``pipeline`` block implies
    ``output_quantity: "rendered"`` unless another quantity is stated; a stated other quantity is refused."""
    pipe = getattr(req, "pipeline", None)
    rendered = req.output_quantity == "rendered"
    if pipe is not None and not rendered and "output_quantity" in req.model_fields_set:
        raise InputError(
            "pipeline", f'a pipeline renders a picture: use output_quantity "rendered" (not {req.output_quantity!r})'
        )
    if pipe is None and not rendered:
        return None
    if req.sensor.kind != "ccd":
        raise InputError("pipeline", "the camera pipeline renders CCD captures; the retina has its own outputs")
    return pipe if pipe is not None else PipelineSpec()


def raw_electrons(mean: np.ndarray, se: np.ndarray, quantity: str, sensor: CCD) -> tuple[np.ndarray, np.ndarray]:
    """Photoelectrons (and their std_error) of a capture in ``electrons`` or ``dn``: (DN − offset)/K."""
    if quantity == "dn":
        k = sensor.conversion_gain_dn_per_e
        return (np.asarray(mean, dtype=np.float64) - sensor.offset_dn) / k, np.asarray(se, dtype=np.float64) / k
    return np.asarray(mean, dtype=np.float64), np.asarray(se, dtype=np.float64)


def colour_fit_for(sensor: CCD, pipe: PipelineSpec) -> tuple[str | None, ColourFit | None]:
    """The Bayer pattern of the sensor (None: monochrome) and, for colour, the ColorChecker fit of its QE curves."""
    pattern = bayer_pattern(sensor.cfa, sensor.class_names)
    if pattern is None:
        return None, None
    curves = dict(zip(sensor.class_names, sensor.quantum_efficiency_curves()))
    return pattern, fit_colour_correction([curves[c] for c in "RGB"], pipe.illuminant, pipe.output)


def render_capture(result: CaptureResult, sensor: CCD, pipe: PipelineSpec, t0: float) -> RenderedCaptureResult:
    """The raw capture ``result`` (electrons or DN) rendered through ``pipe``."""
    t1 = time.perf_counter()
    raw, raw_se = raw_electrons(result.mean, result.std_error, result.quantity, sensor)
    pattern, fit = colour_fit_for(sensor, pipe)
    out = render(raw, raw_se, pattern, pipe, fit)
    plan = dict(result.plan)
    plan["pipeline"] = out.steps
    plan["notes"] = [
        *plan.get("notes", []),
        "rendered: std_error is the raw capture's Monte Carlo error propagated through the pipeline's linear "
        "steps (not the sensor's temporal noise)",
    ]
    t2 = time.perf_counter()
    return RenderedCaptureResult(
        quantity="rendered",
        units=RENDERED_UNITS[pipe.output],
        mean=out.linear,
        std_error=out.std_error,
        plan=plan,
        timing_s=t2 - t0,
        request=result.request,
        timings_s={**result.timings_s, "pipeline": t2 - t1, "total": t2 - t0},
        std_error_dof=None,
        raw_quantity=result.quantity,
        raw=raw,
        raw_std_error=raw_se,
        encoded=out.encoded,
        output=pipe.output,
    )


@dataclass
class RenderedCaptureResult(CaptureResult):
    """A capture rendered to a picture: ``mean`` and ``std_error`` are (rows, columns, 3) linear values of the
    output space (diffuse white Y = 1), ``raw`` the photoelectrons the pipeline started from, ``encoded`` the
    8-bit picture."""

    raw_quantity: str = "dn"
    raw: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    raw_std_error: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    encoded: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3), dtype=np.uint8))
    output: str = "srgb"

    @property
    def channel_names(self) -> tuple[str, str, str]:
        return ("X", "Y", "Z") if self.output == "xyz" else ("R", "G", "B")

    def json_arrays(self) -> dict[str, Any]:
        return {
            "channels": list(self.channel_names),
            "mean": codecs.rows(self.mean),
            "std_error": codecs.rows(self.std_error),
        }

    def exr_channels(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for k, name in enumerate(self.channel_names):
            out[name] = self.mean[..., k]
            out[f"{name}_std_error"] = self.std_error[..., k]
        out["raw_e"] = self.raw
        out["raw_e_std_error"] = self.raw_std_error
        return out

    def to_png(self) -> bytes:
        """The encoded picture (8-bit, sRGB transfer function)."""
        return codecs.png_bytes(self.encoded)
