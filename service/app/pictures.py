"""Pictures of capture results people would rather look at than read (``format=png`` with ``view``):

- ``preview`` — the 8-bit image itself (the default; unchanged bytes);
- ``figure`` — a CCD capture in true colour where the sensor has colour (a rendered capture, or an electrons /
  DN capture of a Bayer sensor put through the default pipeline), otherwise false colour with a colour bar in
  the quantity's units; a scale bar in µm on the sensor, or axes in µm (``axes``); a retina capture as its
  cone mosaic with an L/M/S legend and a scale bar;
- ``std_error`` — the standard-error map as its own false-colour figure (same units as the quantity).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from sensor_models.retina_output import mosaic_picture
from service.app import plots
from service.app.build import build_ccd
from service.app.pipeline import PipelineSpec, render
from service.app.pipeline_capture import RenderedCaptureResult, colour_fit_for, raw_electrons
from service.app.requests import CCDSensor
from service.app.results import CaptureResult, Result, RetinaCaptureResult
from service.engine.errors import InputError

__all__ = ["VIEWS", "View", "picture_png"]

View = Literal["preview", "figure", "std_error"]
VIEWS = ("preview", "figure", "std_error")


def _short_units(units: str) -> str:
    return units.split(" (")[0]


def picture_png(result: Result, view: str = "preview", axes: bool = False) -> bytes:
    """PNG of ``result`` in ``view`` (see the module docstring)."""
    if view == "preview":
        return result.to_png()
    if view not in VIEWS:
        raise InputError("view", f"unknown view {view!r}; expected one of {', '.join(VIEWS)}")
    if isinstance(result, RetinaCaptureResult):
        return _retina(result, view)
    if not isinstance(result, CaptureResult):
        raise InputError("view", "figure and std_error views are drawn for captures")
    sensor_spec = result.request["sensor"]
    pitch = float(sensor_spec["pitch_m"])
    rows, cols = result.shape
    units = _short_units(result.units)
    if view == "std_error":
        se = np.asarray(result.std_error, dtype=np.float64)
        if se.ndim == 3:  # rendered: the std_error of luminance-like G channel
            se = se[..., 1]
            units = "linear output (G or Y channel), diffuse white = 1"
        title = f"standard error of {result.quantity} ({rows} × {cols})"
        finite = se[np.isfinite(se)]
        if finite.size and not np.any(finite):
            title += ": 0 everywhere (every sampled dimension integrated exactly)"
        elif finite.size < se.size:
            title += f": unknown at {se.size - finite.size} photosites (blank)"
        return plots.capture_figure_png(se, pitch, title, units, axes=axes, cmap="magma")
    if isinstance(result, RenderedCaptureResult):
        title = f"rendered ({result.output}, {result.plan['pipeline']['demosaic']['method'] or 'monochrome'})"
        return plots.capture_figure_png(result.encoded, pitch, title, "", rgb=True, axes=axes)
    sensor = build_ccd(CCDSensor(**{k: v for k, v in sensor_spec.items() if k != "preset"}))
    if result.quantity in ("electrons", "dn") and len(sensor.class_names) > 1:
        pipe = PipelineSpec(raw="dn" if result.quantity == "dn" else "electrons")
        pattern, fit = colour_fit_for(sensor, pipe)
        raw, raw_se = raw_electrons(result.mean, result.std_error, result.quantity, sensor)
        out = render(raw, raw_se, pattern, pipe, fit)
        title = f"{result.quantity} through the default pipeline (true colour, {pipe.demosaic}, D65)"
        return plots.capture_figure_png(out.encoded, pitch, title, "", rgb=True, axes=axes)
    title = f"{result.quantity} ({rows} × {cols})"
    if len(sensor.class_names) > 1:
        title += ": raw colour mosaic"
    return plots.capture_figure_png(np.asarray(result.mean), pitch, title, units, axes=axes)


def _retina(result: RetinaCaptureResult, view: str) -> bytes:
    values = result.mean if view == "figure" else result.std_error
    pic = mosaic_picture(result.cones, np.nan_to_num(np.asarray(values, dtype=np.float64)))
    x = np.asarray(result.cones["x_m"])
    d = np.asarray(result.cones["aperture_diameter_m"])
    y = np.asarray(result.cones["y_m"])
    span = float(max(x.max() - x.min(), y.max() - y.min()) + 2 * d.max()) if x.size else 1e-6
    span_x = span * pic.shape[1] / max(pic.shape[0], pic.shape[1])
    t = np.asarray(result.cones["type"])
    counts = (int((t == 0).sum()), int((t == 1).sum()), int((t == 2).sum()))
    what = result.quantity if view == "figure" else f"standard error of {result.quantity}"
    title = f"{what}: {t.size} cones, shade ∝ value / max"
    return plots.retina_figure_png(pic, span_x, title, counts)
