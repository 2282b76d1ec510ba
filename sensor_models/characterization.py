"""EMVA 1288 characterization (Release 4.0, linear camera model) of a simulated sensor.

The measurement is simulated on the CCD chain directly (no Monte Carlo integrator): flat fields of a
known mean photon count per pixel μp = A·E·t·λ/(hc) (A = pitch², the whole pixel, as EMVA 1288
counts photons; E the irradiance, W/m²; t the exposure, s; λ the wavelength) of monochromatic light from
a homogeneous disk source of f-number 8 (the EMVA 1288 set-up).  Expected photoelectrons per pixel are
η_EMVA·μp (:meth:`sensor_models.ccd.CCD.emva_quantum_efficiency`), and the sensor's chain turns them
into DN frames.

Measurement series (per colour channel; pixels of the other classes are simulated but not analysed):

- dark pairs at the series' exposure time;
- a pre-scan doubling μp until the signal stops growing (saturation is then bracketed), a coarse ramp
  that locates the saturation point, the main ramp of ``steps`` irradiations from dark to 1.25 × the
  saturation irradiation, ``refine_steps`` more around the saturation point, and one pair far beyond it;
- dark pairs at several exposure times (dark current);
- stacks of ``spatial_frames`` frames in the dark and at 50 % of saturation (DSNU, PRNU).

Analysis (EMVA 1288 Release 4.0, linear camera model; the saturation point as in the EMVA reference
implementation ``emva1288``):

- μy = mean of (A + B)/2, σy² = Σ((A − μA) − (B − μB))²/(2(N − 1)) (A − B cancels fixed patterns);
- saturation: the step of maximal σy² (μp.sat, μy.sat); μe.sat = η μp.sat;
- K: least-squares slope through the origin of σy² − σy.dark² against μy − μy.dark up to 70 % of
  μy.sat − μy.dark; responsivity R the slope of μy − μy.dark against μp over the same range; η = R/K;
- σd = √(σy.dark² − 1/12)/K (σy.dark² floored at 0.24 DN², where quantization dominates);
- SNR_max = √μe.sat; μe.min = √(σd² + 1/4) + 1/2, μp.min = μe.min/η; DR = μp.sat/μp.min;
- dark current: slope of μy.dark against exposure time / K (e⁻/s); also from the variance slope / K²;
- DSNU1288 = s_y.dark/K (e⁻), PRNU1288 = √(s_y² − s_y.dark²)/(μy − μy.dark) at 50 % saturation, with
  s² = (spatial variance of the L-frame mean) − (mean temporal variance)/L;
- linearity error: relative deviations from the fit minimising them, between 5 % and 95 % of saturation.

The EMVA saturation capacity (the variance maximum) lies a few σ below the level where the output clips
(about 2.7 √μe for pure shot noise: 3.6 % for a 6000 e⁻ well, 1.2 % for 70 000 e⁻), because the
temporal variance starts to fall once the brightest fluctuations clip.  So the clip level itself is
also reported: ``saturation_capacity_plateau_e`` = (μy − μy.dark)/K far beyond saturation.

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

EMVA 1288 working group (n.d.). emva1288: the reference implementation of the EMVA 1288 standard.
https://github.com/EMVA1288/emva1288

Janesick, J. R. (2007). *Photon Transfer: DN → λ*. SPIE Press. https://doi.org/10.1117/3.725073
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import numpy.typing as npt

from service.engine.errors import InputError
from service.engine.spectra import HC_J_NM, Spectrum

from .ccd import CCD
from .spec import CharacterizationRequest

__all__ = [
    "EMVA_RELEASE",
    "Bench",
    "analyse_dark_current",
    "analyse_sensitivity",
    "analyse_spatial",
    "built_with",
    "default_roi",
    "frames_per_channel",
    "measure_channel",
]

EMVA_RELEASE = "EMVA 1288 Release 4.0 (linear camera model)"
QUANTIZATION_VAR_DN2 = 1.0 / 12.0
DARK_VAR_FLOOR_DN2 = 0.24
TARGET_PIXELS_PER_CHANNEL = 16384
DEFAULT_MAX_DARK_EXPOSURE_S = 300.0
DARK_SERIES_POINTS = 8
COARSE_STEPS = 24
PRESCAN_MAX = 80  # doublings of μp from 1 photon: up to 2^80 ≈ 1.2e24 photons


# ---------------------------------------------------------------- measurement bench
class Bench:
    """A simulated EMVA bench: one sensor (ROI), one channel, monochromatic light, one random stream."""

    def __init__(
        self,
        ccd: CCD,
        channel: int,
        wavelength_nm: float,
        exposure_s: float,
        illumination_f_number: float,
        rng: np.random.Generator,
    ) -> None:
        self.ccd = ccd
        self.exposure_s = float(exposure_s)
        self.wavelength_nm = float(wavelength_nm)
        self.rng = rng
        cls = ccd.class_map()
        self.mask = cls == channel
        self.n = int(self.mask.sum())
        self.eta = ccd.emva_quantum_efficiency(wavelength_nm, illumination_f_number)
        self.eta_map = self.eta[cls]
        self.pixel_area_m2 = ccd.pitch_m * ccd.pitch_m

    def frame(self, mu_p: float, exposure_s: float | None = None) -> np.ndarray:
        """One DN frame for a flat field of μp photons per pixel."""
        t = self.exposure_s if exposure_s is None else exposure_s
        charge = self.ccd.collect(mu_p * self.eta_map, t, self.rng)
        return self.ccd.read_out(charge, self.rng)

    def pair(self, mu_p: float, exposure_s: float | None = None) -> tuple[float, float]:
        """(μy, σy²) of the channel's pixels from a pair of frames (EMVA 1288 mean and difference variance)."""
        a = self.frame(mu_p, exposure_s)[self.mask]
        b = self.frame(mu_p, exposure_s)[self.mask]
        return 0.5 * (a.mean() + b.mean()), float(np.var(a - b, ddof=1) / 2.0)

    def stack(self, mu_p: float, frames: int) -> tuple[float, float, float]:
        """(mean, spatial variance of the L-frame mean, mean temporal variance) of the channel's pixels."""
        s = np.zeros(self.n)
        s2 = np.zeros(self.n)
        for _ in range(frames):
            y = self.frame(mu_p)[self.mask]
            s += y
            s2 += y * y
        avg = s / frames
        temporal = np.maximum(s2 - frames * avg * avg, 0.0) / (frames - 1)
        return float(avg.mean()), float(np.var(avg, ddof=1)), float(temporal.mean())

    def irradiance_w_m2(self, mu_p: npt.ArrayLike) -> np.ndarray:
        """E = μp·hc/(A·t·λ), W/m², of a flat field of μp photons per pixel."""
        e: np.ndarray = np.asarray(mu_p) * (HC_J_NM / self.wavelength_nm) / (self.pixel_area_m2 * self.exposure_s)
        return e


# ---------------------------------------------------------------- analysis (numbers in, figures out)
def analyse_sensitivity(
    mu_p: npt.ArrayLike, mean_dn: np.ndarray, var_dn2: npt.ArrayLike, dark_mean_dn: float, dark_var_dn2: float
) -> dict[str, Any]:
    """EMVA 1288 sensitivity figures from the photon-transfer series (arrays sorted by μp).

    Returns K (DN/e⁻), R (DN/photon), η, σd (e⁻), the saturation point, SNR_max, μp.min, DR and the
    linearity errors, with the indices used.  Raises ValueError if the series cannot be analysed.
    """
    mu_p = np.asarray(mu_p, dtype=np.float64)
    x = np.asarray(mean_dn, dtype=np.float64) - dark_mean_dn
    y = np.asarray(var_dn2, dtype=np.float64) - dark_var_dn2
    i_sat = int(np.argmax(var_dn2))
    x_sat = x[i_sat]
    if not x_sat > 0:
        raise ValueError("no signal above the dark level: the series does not reach saturation")
    idx = np.arange(mu_p.size)
    fit = (idx <= i_sat) & (x <= 0.7 * x_sat) & (mu_p > 0)
    if np.count_nonzero(fit) < 2:
        raise ValueError("fewer than two irradiation steps below 70 % of saturation: add steps")
    K = float(np.sum(x[fit] * y[fit]) / np.sum(x[fit] ** 2))
    R = float(np.sum(x[fit] * mu_p[fit]) / np.sum(mu_p[fit] ** 2))
    if not K > 0:
        raise ValueError("the photon-transfer slope is not positive: no shot noise visible")
    eta = R / K
    s2_dark = max(float(dark_var_dn2), DARK_VAR_FLOOR_DN2)
    sigma_d = math.sqrt(s2_dark - QUANTIZATION_VAR_DN2) / K
    mu_p_sat = float(mu_p[i_sat])
    mu_e_sat = eta * mu_p_sat
    mu_e_min = math.sqrt(sigma_d**2 + 0.25) + 0.5
    mu_p_min = mu_e_min / eta
    dr = mu_p_sat / mu_p_min
    lin = (x >= 0.05 * x_sat) & (x <= 0.95 * x_sat) & (idx <= i_sat)
    le_min = le_max = float("nan")
    if np.count_nonzero(lin) >= 2:
        # minimise Σ((x − (a μp + b))/x)²: weighted least squares with weights 1/x
        A = np.stack([mu_p[lin] / x[lin], 1.0 / x[lin]], axis=1)
        (a, b), *_ = np.linalg.lstsq(A, np.ones(np.count_nonzero(lin)), rcond=None)
        dev = 100.0 * (x[lin] - (a * mu_p[lin] + b)) / (a * mu_p[lin] + b)
        le_min, le_max = float(dev.min()), float(dev.max())
    return {
        "system_gain_dn_per_e": K,
        "inverse_system_gain_e_per_dn": 1.0 / K,
        "responsivity_dn_per_photon": R,
        "quantum_efficiency": eta,
        "temporal_dark_noise_dn": math.sqrt(s2_dark),
        "temporal_dark_noise_e": sigma_d,
        "dark_noise_quantization_limited": bool(dark_var_dn2 < DARK_VAR_FLOOR_DN2),
        "saturation_irradiation_photons": mu_p_sat,
        "saturation_mean_dn": float(mean_dn[i_sat]),
        "saturation_capacity_e": mu_e_sat,
        "snr_max": math.sqrt(mu_e_sat),
        "snr_max_db": 20.0 * math.log10(math.sqrt(mu_e_sat)),
        "absolute_sensitivity_threshold_e": mu_e_min,
        "absolute_sensitivity_threshold_photons": mu_p_min,
        "dynamic_range": dr,
        "dynamic_range_db": 20.0 * math.log10(dr),
        "linearity_error_min_percent": le_min,
        "linearity_error_max_percent": le_max,
        "_fit_indices": idx[fit].tolist(),
        "_saturation_index": i_sat,
    }


def analyse_dark_current(
    exposure_s: npt.ArrayLike, mean_dn: npt.ArrayLike, var_dn2: npt.ArrayLike, K: float, max_mean_dn: float
) -> dict[str, Any]:
    """Dark current (e⁻/s) from the slope of the dark mean (and variance) against exposure time.

    Points whose mean exceeds ``max_mean_dn`` (half the saturation level) are left out.
    """
    t = np.asarray(exposure_s, dtype=np.float64)
    m = np.asarray(mean_dn, dtype=np.float64)
    v = np.asarray(var_dn2, dtype=np.float64)
    use = m <= max_mean_dn
    if np.count_nonzero(use) < 2 or np.ptp(t[use]) <= 0:
        return {
            "dark_current_e_per_s": float("nan"),
            "dark_current_from_variance_e_per_s": float("nan"),
            "dark_series_points_used": int(np.count_nonzero(use)),
        }
    slope_m = np.polyfit(t[use], m[use], 1)[0]
    slope_v = np.polyfit(t[use], v[use], 1)[0]
    return {
        "dark_current_e_per_s": float(slope_m / K),
        "dark_current_from_variance_e_per_s": float(slope_v / K**2),
        "dark_series_points_used": int(np.count_nonzero(use)),
    }


def analyse_spatial(
    dark: tuple[float, float, float], bright: tuple[float, float, float], frames: int, K: float
) -> dict[str, Any]:
    """DSNU1288 (e⁻) and PRNU1288 (%) from (mean, s²_measured, σ²_stack) of a dark and a 50 % stack."""
    s2_dark = dark[1] - dark[2] / frames
    s2_bright = bright[1] - bright[2] / frames
    signal = bright[0] - dark[0]
    return {
        "dsnu1288_e": math.sqrt(max(s2_dark, 0.0)) / K,
        "prnu1288_percent": 100.0 * math.sqrt(max(s2_bright - s2_dark, 0.0)) / signal if signal > 0 else float("nan"),
        "spatial_frames": frames,
    }


# ---------------------------------------------------------------- the measurement of one channel
def _default_wavelength(curve: Spectrum) -> float:
    """Middle of the wavelengths where η_c is maximal (nm)."""
    v = curve.values
    top = np.nonzero(v >= v.max() * (1 - 1e-12))[0]
    return float(0.5 * (curve.wavelengths_nm[top[0]] + curve.wavelengths_nm[top[-1]]))


def measure_channel(
    ccd: CCD, channel: int, wavelength_nm: float, req: CharacterizationRequest, rng: np.random.Generator
) -> dict[str, Any]:
    """Simulate the EMVA 1288 series for one channel of ``ccd`` (already cut to the ROI) and analyse it."""
    name = ccd.class_names[channel]
    bench = Bench(ccd, channel, wavelength_nm, req.exposure_s, req.illumination_f_number, rng)
    if bench.eta[channel] <= 0:
        raise InputError("wavelength_nm", f"channel {name} has no quantum efficiency at {wavelength_nm:g} nm")
    darks = [bench.pair(0.0) for _ in range(req.dark_pairs)]
    dark_mean = float(np.mean([d[0] for d in darks]))
    dark_var = float(np.mean([d[1] for d in darks]))

    # pre-scan: double μp until the signal stops growing
    floor = 50.0 * math.sqrt(max(dark_var, DARK_VAR_FLOOR_DN2) / bench.n) + 1.0
    mu, prev, mu_hi = 1.0, None, None
    for _ in range(PRESCAN_MAX):
        s = float(bench.frame(mu)[bench.mask].mean()) - dark_mean
        if prev is not None and s > floor and s <= 1.05 * prev:
            mu_hi = mu
            break
        prev = s
        mu *= 2.0
    if mu_hi is None:
        raise InputError("sensor", f"channel {name} did not saturate below {mu:.3g} photons per pixel")

    points: dict[float, tuple[float, float]] = {}

    def measure(values: Iterable[float]) -> None:
        for m in values:
            m = float(m)
            if m not in points:
                points[m] = bench.pair(m)

    measure(np.linspace(mu_hi / COARSE_STEPS, mu_hi, COARSE_STEPS))
    mu_sat_coarse = max(points, key=lambda m: points[m][1])
    measure(np.linspace(0.0, 1.25 * mu_sat_coarse, req.steps))
    if req.refine_steps:
        grid = sorted(points)
        i = grid.index(max(points, key=lambda m: points[m][1]))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        measure(np.linspace(lo, hi, req.refine_steps + 2)[1:-1])
    deep = 2.0 * mu_hi
    measure([deep])
    mu_p = np.array(sorted(points))
    mean = np.array([points[m][0] for m in mu_p])
    var = np.array([points[m][1] for m in mu_p])

    try:
        sens = analyse_sensitivity(mu_p, mean, var, dark_mean, dark_var)
    except ValueError as exc:
        raise InputError("sensor", f"channel {name}: {exc}") from None
    K = sens["system_gain_dn_per_e"]
    plateau_e = (points[deep][0] - dark_mean) / K

    t_dark = (
        np.asarray(req.dark_exposures_s, dtype=np.float64)
        if req.dark_exposures_s is not None
        else np.linspace(req.exposure_s, max(DEFAULT_MAX_DARK_EXPOSURE_S, req.exposure_s * 10), DARK_SERIES_POINTS)
    )
    dark_series = [bench.pair(0.0, float(t)) for t in t_dark]
    dmean = np.array([d[0] for d in dark_series])
    dvar = np.array([d[1] for d in dark_series])
    dark = analyse_dark_current(
        t_dark, dmean, dvar, K, max_mean_dn=dark_mean + 0.5 * (sens["saturation_mean_dn"] - dark_mean)
    )

    mu_half = 0.5 * sens["saturation_irradiation_photons"]
    spatial = analyse_spatial(
        bench.stack(0.0, req.spatial_frames), bench.stack(mu_half, req.spatial_frames), req.spatial_frames, K
    )

    fit_idx = sens.pop("_fit_indices")
    i_sat = sens.pop("_saturation_index")
    figures = {**sens, "saturation_capacity_plateau_e": plateau_e, **dark, **spatial}
    built = built_with(ccd, channel, wavelength_nm, req)
    rel = {}
    for key, expected in built.items():
        got = figures.get(key)
        if got is not None and expected not in (None, 0) and np.isfinite(got):
            rel[key] = (got - expected) / expected
    return {
        "channel": name,
        "wavelength_nm": wavelength_nm,
        "pixels": bench.n,
        "figures": figures,
        "built_with": built,
        "relative_error": rel,
        "photon_transfer": {
            "mu_p_photons": mu_p.tolist(),
            "irradiance_w_m2": bench.irradiance_w_m2(mu_p).tolist(),
            "mean_dn": mean.tolist(),
            "variance_dn2": var.tolist(),
            "dark_mean_dn": dark_mean,
            "dark_variance_dn2": dark_var,
            "fit_indices": [int(fit_idx[0]), int(fit_idx[-1])],
            "saturation_index": i_sat,
        },
        "dark_series": {"exposure_s": t_dark.tolist(), "mean_dn": dmean.tolist(), "variance_dn2": dvar.tolist()},
    }


def built_with(ccd: CCD, channel: int, wavelength_nm: float, req: CharacterizationRequest) -> dict[str, float]:
    """The figures the sensor was built with, in EMVA 1288 terms, for comparison with the measured ones.

    η: :meth:`CCD.emva_quantum_efficiency`; σd = √(σ_read² + μd(t)); the clip level min(well, ADC top) − μd
    (photoelectrons; ``saturation_capacity_plateau_e``); dark current at the sensor temperature.
    """
    mu_d = ccd.dark_electrons(req.exposure_s)
    return {
        "quantum_efficiency": float(ccd.emva_quantum_efficiency(wavelength_nm, req.illumination_f_number)[channel]),
        "system_gain_dn_per_e": float(ccd.conversion_gain_dn_per_e),
        "temporal_dark_noise_e": math.sqrt(ccd.read_noise_e**2 + mu_d),
        "saturation_capacity_plateau_e": ccd.saturation_e - mu_d,
        "dark_current_e_per_s": ccd.dark_current_at_temperature_e_per_s,
        "dsnu1288_e": float(ccd.dsnu_e),
        "prnu1288_percent": float(ccd.prnu_percent),
    }


def default_roi(ccd: CCD) -> tuple[int, int]:
    """Square ROI giving the rarest class ≥ 16384 pixels (at most 512 × 512), within the sensor."""
    cls = ccd.cfa_indices
    frac = min(np.count_nonzero(cls == c) for c in range(len(ccd.class_names))) / cls.size
    side = int(math.ceil(math.sqrt(TARGET_PIXELS_PER_CHANNEL / frac)))
    period = max(cls.shape)
    side = min(512, -(-side // period) * period)
    return min(side, ccd.rows), min(side, ccd.columns)


def frames_per_channel(request: CharacterizationRequest) -> int:
    """Upper bound on the frames simulated per channel (pre-scan, ramps, darks, stacks)."""
    n_dark = len(request.dark_exposures_s) if request.dark_exposures_s is not None else DARK_SERIES_POINTS
    return (
        PRESCAN_MAX
        + 2 * (COARSE_STEPS + request.steps + request.refine_steps + 1)
        + 2 * request.dark_pairs
        + 2 * n_dark
        + 2 * request.spatial_frames
    )


# ---------------------------------------------------------------- plot
