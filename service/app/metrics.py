"""Image-quality metrics (``POST /v1/analysis/sfr``, ``/snr``, ``/color_checker``), on a capture request or on an
image a capture returned.

- **e-SFR** (ISO 12233 slanted edge, :mod:`service.app.metrics_sfr`): ESF, LSF, MTF, MTF50, MTF at Nyquist.
- **SNR per uniform patch**: the capture's expected photoelectrons are integrated once, then the sensor's
  temporal noise (shot, dark, read, quantization: the EMVA 1288 chain of :class:`sensor_models.ccd.CCD`) is drawn
  ``repeats`` times with different seeds, at each exposure time; per patch the mean signal above the dark level,
  the temporal variance (per photosite over the repeats, averaged over the patch), SNR = (μy − μy.dark)/σy, and
  the photon-transfer line σ²y − σ²y.dark = K (μy − μy.dark) fitted through the origin (EMVA 1288 §6.3: points up
  to 70 % of saturation).
- **ΔE2000 per ColorChecker patch**: each of the 24 patches (colour-science's ``ColorChecker N Ohta``
  reflectances) under the illuminant at a stated white luminance is captured as a uniform scene, the raw patches
  are assembled into one chart mosaic and rendered by the pipeline, and each patch's rendered colour is compared
  (CIEDE2000, colour-science) with its true colour: its XYZ under the illuminant, adapted (CAT02) to the output
  white.  The white level is the expected green photoelectrons of the perfect reflector, so the comparison has
  no free scale.

References
----------
European Machine Vision Association (2021). *EMVA Standard 1288*, Release 4.0 Linear.
https://www.emva.org/standards-technology/emva-1288/
International Organization for Standardization (2017). *ISO 12233:2017*, Annex D.
Sharma, G., Wu, W. & Dalal, E. N. (2005). The CIEDE2000 color-difference formula. *Color Research &
Application*, 30(1), 21–30. https://doi.org/10.1002/col.20070
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from sensor_models.ccd import Electronics
from sensor_models.spec import CCDSensor
from service.app import codecs
from service.app.build import build_ccd
from service.app.capture import capture
from service.app.metrics_sfr import EdgeSFR, box_pixel_mtf, slanted_edge_sfr
from service.app.pipeline import (
    PipelineSpec,
    chart_data,
    delta_e_2000,
    output_to_xyz,
    render,
    true_chart_xyz,
    xyz_to_lab,
)
from service.app.pipeline_capture import RenderedCaptureResult, colour_fit_for
from service.app.requests import CaptureRequest
from service.app.results import CaptureResult
from service.app.validation import validated
from service.engine.errors import InputError, LimitError
from service.engine.limits import Limits
from service.engine.spectra import colour_science

__all__ = [
    "ColorCheckerRequest",
    "ColorCheckerResult",
    "PatchSpec",
    "SFRRequest",
    "SFRResult",
    "SNRRequest",
    "SNRResult",
    "color_checker",
    "sfr",
    "snr",
]

MAX_REPEATS = 256


class Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class SFRRequest(Spec):
    """A slanted-edge e-SFR: of a capture (``capture``, run here; a CCD in a linear quantity) or of an image
    (``image``: rows of values, e.g. a capture's ``mean``, with its ``pitch_m``)."""

    capture: CaptureRequest | None = Field(None, description="a capture request whose result is measured")
    image: list[list[float]] | None = Field(
        None, description="rows (top first) of linear values, e.g. the mean of a capture result"
    )
    pitch_m: float | None = Field(None, gt=0.0, le=1e-2, description="photosite pitch of image, metres")
    oversampling: int = Field(4, ge=2, le=16, description="ESF bins per pixel")

    @model_validator(mode="after")
    def _one(self):
        if (self.capture is None) == (self.image is None):
            raise ValueError("give exactly one of capture and image")
        return self


class PatchSpec(Spec):
    """A rectangle of photosites: top-left (row, column) and size."""

    row: int = Field(ge=0, description="top row")
    column: int = Field(ge=0, description="left column")
    rows: int = Field(ge=1, description="rows")
    columns: int = Field(ge=1, description="columns")


class SNRRequest(Spec):
    """SNR per uniform patch over repeated captures with different seeds, at one or more exposure times."""

    capture: CaptureRequest = Field(description="the capture (a CCD); its output_quantity is replaced by dn")
    repeats: int = Field(
        16, ge=2, le=MAX_REPEATS, description="captures per exposure, with seeds seed … seed+repeats−1"
    )
    exposures_s: list[Annotated[float, Field(gt=0.0, le=3600.0)]] | None = Field(
        None, min_length=1, max_length=64, description="exposure times, seconds (default: the capture's own)"
    )
    patches: list[PatchSpec] | None = Field(
        None, min_length=1, max_length=64, description="uniform patches (default: the whole sensor)"
    )


class ColorCheckerRequest(Spec):
    """ΔE2000 per ColorChecker patch: the chart under an illuminant captured by a sensor (each patch a uniform
    capture, ``sensor``) and rendered by a pipeline; or a rendered capture of a ``color_checker`` scene
    (``capture``), its patches located from the chart's layout and the optics' magnification."""

    sensor: CCDSensor | None = Field(None, description="a CCD with a Bayer colour filter array of classes R, G, B")
    capture: CaptureRequest | None = Field(
        None,
        description='a capture of a scene of kind "color_checker", rendered (output_quantity "rendered" is set '
        "if not given); each patch must cover at least 4 × 4 photosites",
    )
    pipeline: PipelineSpec = Field(
        default_factory=lambda: PipelineSpec(raw="electrons"), description="with sensor: the pipeline"
    )
    white_luminance_cd_m2: float = Field(
        100.0, gt=0.0, le=1e7, description="luminance of the perfect white reflector under the illuminant, cd/m²"
    )
    exposure_s: float = Field(0.01, gt=0.0, le=3600.0, description="exposure time, seconds")
    patch_photosites: int = Field(16, ge=4, le=128, description="side of each patch in photosites (even)")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="seed of the patch captures (patch i uses seed + i)")

    @model_validator(mode="after")
    def _even(self):
        if (self.sensor is None) == (self.capture is None):
            raise ValueError("give exactly one of sensor and capture")
        if self.patch_photosites % 2:
            raise ValueError("patch_photosites must be even (the Bayer phase repeats every 2 photosites)")
        return self


# ==================================================================================== e-SFR
@dataclass
class SFRResult:
    """An e-SFR with the box-pixel reference of the sensor that took it (when known)."""

    sfr: EdgeSFR
    reference_mtf: np.ndarray | None
    reference: str | None
    timing_s: float

    def json_body(self) -> dict[str, Any]:
        s = self.sfr
        mm = None if s.pitch_m is None else (s.frequencies_cy_px / (s.pitch_m * 1e3))
        return {
            **s.summary(),
            "esf": {"distance_px": s.distance_px.tolist(), "values": s.esf.tolist()},
            "lsf": {"distance_px": s.distance_px.tolist(), "values": s.lsf.tolist()},
            "mtf": {
                "frequencies_cycles_per_pixel": s.frequencies_cy_px.tolist(),
                "frequencies_cycles_per_mm": None if mm is None else mm.tolist(),
                "values": s.mtf.tolist(),
                "reference": None if self.reference_mtf is None else self.reference_mtf.tolist(),
                "reference_model": self.reference,
            },
            "method": "ISO 12233:2017 e-SFR: per-row centroids, line fit, 1/oversampling-pixel ESF, "
            "central-difference LSF under a Hamming window, |FFT|; derivative and binning corrected",
            "notes": s.notes,
            "timing_s": self.timing_s,
        }

    def to_json(self) -> bytes:
        return codecs.json_bytes(self.json_body(), ascii_only=False)

    def to_png(self) -> bytes:
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.sfr_figure_png(self.sfr, self.reference_mtf, self.reference)


def _linear_capture(req: CaptureRequest, limits: Limits) -> CaptureResult:
    if req.sensor.kind != "ccd":
        raise InputError("capture.sensor.kind", "the metrics measure CCD captures")
    res = capture(req, limits, output_format="exr")
    if res.quantity == "rendered":
        raise InputError("capture.output_quantity", "measure a linear raw quantity (not rendered)")
    return res  # type: ignore[return-value]


def sfr(request, limits: Limits) -> SFRResult:
    """The e-SFR of a capture or an image (see :class:`SFRRequest`)."""
    t0 = time.perf_counter()
    req = validated(SFRRequest, request)
    reference = ref_name = None
    pitch: float | None
    side: float | None
    if req.capture is not None and (req.capture.output_quantity == "rendered" or req.capture.pipeline is not None):
        # a rendered capture (e.g. of a Bayer sensor): the e-SFR of its luminance Y; demosaicing has no closed form
        if req.capture.sensor.kind != "ccd":
            raise InputError("capture.sensor.kind", "the metrics measure CCD captures")
        res = capture(req.capture, limits, output_format="exr")
        assert isinstance(res, RenderedCaptureResult)
        to_xyz = output_to_xyz({"srgb": "sRGB", "display_p3": "Display P3", "xyz": None}[res.output])
        image, pitch, field, side = (
            (res.mean @ to_xyz.T)[..., 1],
            float(res.request["sensor"]["pitch_m"]),
            "capture",
            None,
        )
    elif req.capture is not None:
        res = _linear_capture(req.capture, limits)
        ccd = build_ccd(req.capture.sensor)
        image, pitch, field = res.mean, ccd.pitch_m, "capture"
        if len(ccd.class_names) > 1:
            raise InputError(
                "capture.sensor.cfa",
                "the e-SFR of a raw colour mosaic mixes channels: use a monochrome sensor, or output_quantity "
                '"rendered" (the e-SFR of the rendered luminance)',
            )
        side = float(np.sqrt(ccd.effective_fill_factor))
    else:
        assert req.image is not None
        n = sum(len(r) for r in req.image)
        if n > limits.max_json_values:
            raise LimitError("image", f"{n} values exceed the limit of {limits.max_json_values}")
        if any(len(r) != len(req.image[0]) for r in req.image):
            raise InputError("image", "rows must all have the same length")
        image, pitch, field, side = np.asarray(req.image, dtype=np.float64), req.pitch_m, "image", None
    s = slanted_edge_sfr(image, pitch, req.oversampling, field_name=field)
    if side is not None:
        reference = box_pixel_mtf(s.frequencies_cy_px, side, s.edge_angle_deg)
        ref_name = (
            f"box photosite aperture of side {side:.4g} pitch along the edge normal: "
            "|sinc(a f cos θ)·sinc(a f sin θ)| (no optics blur)"
        )
    return SFRResult(s, reference, ref_name, time.perf_counter() - t0)


# ==================================================================================== SNR
@dataclass
class SNRResult:
    """SNR per patch and exposure, and the photon-transfer fit."""

    body: dict[str, Any]

    def json_body(self) -> dict[str, Any]:
        return self.body

    def to_json(self) -> bytes:
        return codecs.json_bytes(codecs.jsonable(self.body), ascii_only=False)

    def to_png(self) -> bytes:
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.snr_figure_png(self.body)


def snr(request, limits: Limits) -> SNRResult:
    """SNR per uniform patch over repeated seeds (see :class:`SNRRequest`)."""
    t0 = time.perf_counter()
    req = validated(SNRRequest, request)
    cap = req.capture
    if cap.sensor.kind != "ccd":
        raise InputError("capture.sensor.kind", "SNR is measured on CCD captures")
    exposures = req.exposures_s or [cap.exposure_s]
    n_sites = cap.sensor.rows * cap.sensor.columns
    if n_sites * req.repeats * len(exposures) > limits.max_samples:
        raise LimitError("repeats", "photosites × repeats × exposures exceed the sample limit")
    patches = req.patches or [PatchSpec(row=0, column=0, rows=cap.sensor.rows, columns=cap.sensor.columns)]
    for i, p in enumerate(patches):
        if p.row + p.rows > cap.sensor.rows or p.column + p.columns > cap.sensor.columns:
            raise InputError(f"patches.{i}", "patch extends beyond the sensor")
    sensor = build_ccd(cap.sensor)
    stages = Electronics(**cap.sensor.electronics.model_dump())
    # expected photoelectrons per second of exposure: integrated once (the scene is static or not, the ratio holds
    # for the static scenes SNR patches are made of); each exposure scales them
    base = cap.model_copy(update={"output_quantity": "electrons", "pipeline": None})
    points: list[dict[str, Any]] = []
    k = sensor.conversion_gain_dn_per_e
    sat = sensor.saturation_e
    for t_exp in exposures:
        e_req = base.model_copy(update={"exposure_s": t_exp, "shutter": cap.shutter})
        expected = np.asarray(_linear_capture(e_req, limits).mean, dtype=np.float64)
        frames = np.empty((req.repeats, *expected.shape))
        dark = np.empty_like(frames)
        for r in range(req.repeats):
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([cap.sampling.seed + r, 0x5A4])))
            frames[r] = sensor.read_out(sensor.collect(expected, t_exp, rng, stages), rng, stages)
            dark[r] = sensor.read_out(sensor.collect(np.zeros_like(expected), t_exp, rng, stages), rng, stages)
        for i, p in enumerate(patches):
            sl = (slice(None), slice(p.row, p.row + p.rows), slice(p.column, p.column + p.columns))
            f, d = frames[sl], dark[sl]
            mu, mu_d = float(f.mean()), float(d.mean())
            var, var_d = float(f.var(axis=0, ddof=1).mean()), float(d.var(axis=0, ddof=1).mean())
            mu_e = float(expected[sl[1:]].mean())
            signal = mu - mu_d
            model = _emva_snr(mu_e, sensor, t_exp, stages)
            points.append(
                {
                    "exposure_s": t_exp,
                    "patch": i,
                    "mean_dn": mu,
                    "dark_mean_dn": mu_d,
                    "temporal_variance_dn2": var,
                    "dark_temporal_variance_dn2": var_d,
                    "expected_electrons": mu_e,
                    "snr": signal / np.sqrt(var) if var > 0 else None,
                    "snr_db": 20 * np.log10(signal / np.sqrt(var)) if var > 0 and signal > 0 else None,
                    "model_snr": model,
                    "below_70_percent_saturation": mu_e < 0.7 * sat,
                }
            )
    x = np.array([p["mean_dn"] - p["dark_mean_dn"] for p in points if p["below_70_percent_saturation"]])
    y = np.array(
        [
            p["temporal_variance_dn2"] - p["dark_temporal_variance_dn2"]
            for p in points
            if p["below_70_percent_saturation"]
        ]
    )
    k_fit = float((x @ y) / (x @ x)) if x.size and (x @ x) > 0 else None
    body = {
        "points": points,
        "photon_transfer": {
            "relation": "σ²y − σ²y.dark = K (μy − μy.dark) (EMVA 1288), fitted through the origin over the points "
            "below 70 % of saturation",
            "system_gain_dn_per_e_fit": k_fit,
            "system_gain_dn_per_e_sensor": k,
            "points_used": int(x.size),
        },
        "model": "SNR = μe / sqrt(σ²read + σ²dark + μe + σ²q/K²), μe the expected photoelectrons (EMVA 1288 linear "
        "model; σ²q = 1/12 DN² with quantization on)",
        "repeats": req.repeats,
        "timing_s": time.perf_counter() - t0,
    }
    return SNRResult(body)


def _emva_snr(mu_e: float, sensor, t_exp: float, stages: Electronics) -> float | None:
    dark = sensor.dark_electrons(t_exp) if stages.dark_current else 0.0
    var = (sensor.read_noise_e**2 if stages.read_noise else 0.0) + (mu_e + dark if stages.shot_noise else 0.0)
    if stages.quantization:
        var += 1.0 / 12.0 / sensor.conversion_gain_dn_per_e**2
    return mu_e / float(np.sqrt(var)) if var > 0 else None


# ==================================================================================== ColorChecker
@dataclass
class ColorCheckerResult:
    """ΔE2000 per patch, the rendered chart and the pipeline's steps."""

    body: dict[str, Any]
    chart: np.ndarray  # (4P, 6P, 3) encoded 8-bit rendered chart
    truth: np.ndarray  # (24, 3) encoded 8-bit true colours

    def json_body(self) -> dict[str, Any]:
        return self.body

    def to_json(self) -> bytes:
        return codecs.json_bytes(codecs.jsonable(self.body), ascii_only=False)

    def to_png(self) -> bytes:
        from service.app import plots  # noqa: PLC0415  (matplotlib, imported on the first figure)

        return plots.color_checker_figure_png(self.body, self.chart, self.truth)


def _patch_request(sensor: dict, wl: np.ndarray, radiance: np.ndarray, req: ColorCheckerRequest, seed: int) -> dict:
    return {
        "scene": {
            "kind": "uniform",
            "radiance": 1.0,
            "spectrum": {"kind": "table", "table": {"wavelengths_nm": wl.tolist(), "values": radiance.tolist()}},
        },
        "sensor": sensor,
        "exposure_s": req.exposure_s,
        "sampling": {"seed": seed},
        "output_quantity": req.pipeline.raw,
    }


def color_checker(request, limits: Limits) -> ColorCheckerResult:
    """ΔE2000 per ColorChecker patch of a sensor + pipeline (see :class:`ColorCheckerRequest`)."""
    t0 = time.perf_counter()
    req = validated(ColorCheckerRequest, request)
    if req.capture is not None:
        return _color_checker_capture(req.capture, limits, t0)
    assert req.sensor is not None
    colour = colour_science()
    p = req.patch_photosites
    sensor_spec = req.sensor.model_dump(mode="json", exclude={"preset"})
    sensor_spec.update(rows=p, columns=p)
    sensor = build_ccd(CCDSensor(**sensor_spec))
    pipe = req.pipeline
    pattern, fit = colour_fit_for(sensor, pipe)
    if pattern is None or fit is None:
        raise InputError("sensor.cfa", "the ColorChecker analysis needs a colour sensor (a Bayer mosaic of R, G, B)")
    wl, e, refl, names = chart_data(pipe.illuminant)
    # absolute radiance: the illuminant scaled so the perfect reflector has the stated luminance
    km = float(colour.constants.CONSTANT_K_M)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    ybar = np.interp(wl, np.asarray(cmfs.wavelengths), np.asarray(cmfs.values)[:, 1])
    scale = req.white_luminance_cd_m2 / (km * float(np.sum(e * ybar) * (wl[1] - wl[0])))
    white_req = _patch_request(sensor_spec, wl, e * scale, req, req.seed)
    white_req["output_quantity"] = "electrons"
    white = capture(white_req, limits)
    g_mask = sensor.class_map() == sensor.class_names.index("G")
    white_e = float(np.asarray(white.mean)[g_mask].mean())
    raw = np.empty((4 * p, 6 * p))
    raw_se = np.empty_like(raw)
    for i in range(24):
        res = capture(_patch_request(sensor_spec, wl, refl[i] * e * scale, req, req.seed + 1 + i), limits)
        r, c = divmod(i, 6)
        m, s = res.mean, res.std_error
        if pipe.raw == "dn":
            m = (np.asarray(m) - sensor.offset_dn) / sensor.conversion_gain_dn_per_e
            s = np.asarray(s) / sensor.conversion_gain_dn_per_e
        raw[r * p : (r + 1) * p, c * p : (c + 1) * p] = m
        raw_se[r * p : (r + 1) * p, c * p : (c + 1) * p] = s
    used = pipe if pipe.white_level_e is not None else pipe.model_copy(update={"white_level_e": white_e})
    out = render(raw, raw_se, pattern, used, fit)
    to_xyz = output_to_xyz(
        {"srgb": "sRGB", "display_p3": "Display P3", "xyz": None}[pipe.output]  # the output's primaries
    )
    q = p // 4  # the central half of each patch (away from the demosaicing's cross-patch interpolation)
    rendered_xyz = np.array(
        [
            out.linear[(i // 6) * p + q : (i // 6 + 1) * p - q, (i % 6) * p + q : (i % 6 + 1) * p - q]
            .reshape(-1, 3)
            .mean(0)
            @ to_xyz.T
            for i in range(24)
        ]
    )
    lab_r = xyz_to_lab(rendered_xyz, fit.white_xyz)
    lab_t = xyz_to_lab(fit.target_xyz, fit.white_xyz)
    de = delta_e_2000(lab_r, lab_t)
    srgb_true = fit.target_xyz @ np.linalg.inv(output_to_xyz("sRGB")).T
    srgb_rend = rendered_xyz @ np.linalg.inv(output_to_xyz("sRGB")).T
    enc = lambda v: np.round(np.asarray(colour.cctf_encoding(np.clip(v, 0, 1), function="sRGB")) * 255)  # noqa: E731
    patches = [
        {
            "index": i,
            "name": names[i],
            "delta_e2000": float(de[i]),
            "true_xyz": fit.target_xyz[i].tolist(),
            "rendered_xyz": rendered_xyz[i].tolist(),
            "true_lab": lab_t[i].tolist(),
            "rendered_lab": lab_r[i].tolist(),
            "true_srgb_8bit": enc(srgb_true[i]).astype(int).tolist(),
            "rendered_srgb_8bit": enc(srgb_rend[i]).astype(int).tolist(),
        }
        for i in range(24)
    ]
    body = {
        "chart": "ColorChecker N Ohta (colour-science SDS_COLOURCHECKERS), 4 × 6 patches in chart order",
        "illuminant": pipe.illuminant,
        "white_luminance_cd_m2": req.white_luminance_cd_m2,
        "delta_e2000_mean": float(de.mean()),
        "delta_e2000_median": float(np.median(de)),
        "delta_e2000_max": float(de.max()),
        "patches": patches,
        "pipeline": out.steps,
        "truth": "each patch's CIE 1931 XYZ under the illuminant (perfect reflector Y = 1), CAT02-adapted to the "
        "output white; ΔE2000 in CIELAB relative to that white; rendered colour = mean of the central half of the "
        "patch; white level = the perfect reflector's expected green photoelectrons",
        "timing_s": time.perf_counter() - t0,
    }
    truth8 = np.array([pp["true_srgb_8bit"] for pp in patches], dtype=np.uint8)
    return ColorCheckerResult(body, out.encoded, truth8)


def _color_checker_capture(cap: CaptureRequest, limits: Limits, t0: float) -> ColorCheckerResult:
    """ΔE2000 per patch of a rendered capture of a ``color_checker`` scene."""
    colour = colour_science()
    if cap.scene.kind != "color_checker":
        raise InputError("capture.scene.kind", 'measure a capture of a scene of kind "color_checker"')
    if cap.output_quantity != "rendered":
        if "output_quantity" in cap.model_fields_set and cap.pipeline is None:
            raise InputError("capture.output_quantity", 'the ColorChecker is measured on output_quantity "rendered"')
        cap = cap.model_copy(update={"output_quantity": "rendered"})
    res = capture(cap, limits)
    assert isinstance(res, RenderedCaptureResult)
    plan_scene = res.plan.get("scene") or {}
    m = float((res.plan.get("optics") or {}).get("magnification", 1.0)) if cap.optics is not None else 1.0
    side = float(plan_scene["patch_side_m"]) * m  # on the sensor (the capture is presented upright)
    cx, cy = (float(v) * m for v in cap.scene.center_m)  # type: ignore[union-attr]
    pitch = float(res.request["sensor"]["pitch_m"])
    rows, cols = res.shape
    half = side / pitch / 4.0  # the central half of each patch, in photosites
    if half < 2.0:
        raise InputError("capture", f"each patch covers {side / pitch:.1f} photosites; it needs at least 8 × 8")
    to_xyz = output_to_xyz({"srgb": "sRGB", "display_p3": "Display P3", "xyz": None}[res.output])
    rendered = np.empty((24, 3))
    for i in range(24):
        r, c = divmod(i, 6)
        col = (cx + (c - 2.5) * side) / pitch + (cols - 1) / 2
        row = (rows - 1) / 2 - (cy + (1.5 - r) * side) / pitch
        r0, r1 = int(np.ceil(row - half)), int(np.floor(row + half)) + 1
        c0, c1 = int(np.ceil(col - half)), int(np.floor(col + half)) + 1
        if r0 < 0 or c0 < 0 or r1 > rows or c1 > cols:
            raise InputError("capture", f"patch {i} ({plan_scene['patches'][i]}) is not on the sensor")
        rendered[i] = res.mean[r0:r1, c0:c1].reshape(-1, 3).mean(0) @ to_xyz.T
    wl, e, refl, names = chart_data(str(plan_scene["illuminant"]), str(plan_scene["reflectances"]), "capture.scene")
    target, white = true_chart_xyz(wl, e, refl, res.output)
    scale = target[18, 1] / rendered[18, 1] if rendered[18, 1] > 0 else 1.0  # the white patch's Y made true
    rendered = rendered * scale
    lab_r, lab_t = xyz_to_lab(rendered, white), xyz_to_lab(target, white)
    de = delta_e_2000(lab_r, lab_t)
    to_srgb = np.linalg.inv(output_to_xyz("sRGB"))
    enc = lambda v: np.round(np.asarray(colour.cctf_encoding(np.clip(v, 0, 1), function="sRGB")) * 255)  # noqa: E731
    patches = [
        {
            "index": i,
            "name": names[i],
            "delta_e2000": float(de[i]),
            "true_xyz": target[i].tolist(),
            "rendered_xyz": rendered[i].tolist(),
            "true_lab": lab_t[i].tolist(),
            "rendered_lab": lab_r[i].tolist(),
            "true_srgb_8bit": enc(target[i] @ to_srgb.T).astype(int).tolist(),
            "rendered_srgb_8bit": enc(rendered[i] @ to_srgb.T).astype(int).tolist(),
        }
        for i in range(24)
    ]
    body = {
        "chart": f"{plan_scene['reflectances']} (the capture's color_checker scene), 4 × 6 patches in chart order",
        "illuminant": plan_scene["illuminant"],
        "white_luminance_cd_m2": plan_scene.get("white_patch_luminance_cd_m2"),
        "delta_e2000_mean": float(de.mean()),
        "delta_e2000_median": float(np.median(de)),
        "delta_e2000_max": float(de.max()),
        "patches": patches,
        "pipeline": res.plan["pipeline"],
        "truth": "each patch's CIE 1931 XYZ under the scene's illuminant (perfect reflector Y = 1), CAT02-adapted to "
        "the output white; rendered colour = mean of the central half of the patch on the sensor, scaled so the "
        "white patch (19) has its true Y; ΔE2000 in CIELAB relative to the output white",
        "exposure_scale": float(scale),
        "timing_s": time.perf_counter() - t0,
    }
    truth8 = np.array([pp["true_srgb_8bit"] for pp in patches], dtype=np.uint8)
    return ColorCheckerResult(body, res.encoded, truth8)
