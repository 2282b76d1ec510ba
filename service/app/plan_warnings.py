"""Warnings that tell the truth about a capture: each a ``code``, a ``message`` and the ``figure`` behind it
(with its ``threshold`` and ``unit``), listed in ``plan.warnings``.

- ``clipped``: photosites at the saturation charge (full well, or the ADC's top code if that comes first);
- ``noise_floor``: photosites whose expected signal is at most the temporal dark noise σ_d (SNR ≤ 1, EMVA 1288:
  σ_d² = σ_read² + μ_dark + σ_q²/K², σ_q² = 1/12 DN²);
- ``defocus_blur``: the geometric blur circle of the scene plane wider than a photosite;
- ``diffraction_limited``: the Airy disk's diameter 2.44·λ̄·N_w (λ̄ the photon-weighted mean wavelength of the
  sensitivity, N_w the working f-number; Born & Wolf 1999 §8.5.2) wider than two photosite pitches;
- ``above_nyquist``: the scene declares content above the sensor's Nyquist frequency 1/(2·pitch) (zone plates,
  gratings, images; frequencies carried to the sensor plane by the magnification);
- ``adaptive_cap``: adaptive sampling stopped at ``max_samples_per_pixel`` before reaching the target error.

References
----------
European Machine Vision Association (2021). EMVA Standard 1288, Release 4.0 Linear.
https://www.emva.org/standards-technology/emva-1288/

Born, M. & Wolf, E. (1999). *Principles of Optics*, 7th ed. Cambridge University Press.
https://doi.org/10.1017/CBO9781139644181
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["counts_warnings", "imaging_warnings", "warning"]


def warning(code: str, message: str, figure: float, threshold: float, unit: str) -> dict:
    """One warning: machine-readable ``code``, a sentence, the figure that triggered it, its threshold, unit."""
    return {"code": code, "message": message, "figure": float(figure), "threshold": float(threshold), "unit": unit}


def _mean_wavelength_nm(responses) -> float:
    """Photon-weighted mean wavelength ∫Q λ·λ dλ / ∫Q λ dλ over all classes, nm."""
    grid = np.arange(200.0, 3000.0, 1.0)
    w = sum(np.asarray(q(grid)) for q in responses) * grid
    total = float(np.sum(w))
    return float(np.sum(w * grid) / total) if total > 0 else 550.0


def imaging_warnings(
    scene, optics, pitch_m: float, shape: tuple[int, int], responses, est, sampling, diffraction: bool
) -> list[dict]:
    """Warnings about the optics, the scene's bandwidth and the sampling (before the electronics)."""
    out = []
    blur = optics.blur_diameter_m() if hasattr(optics, "blur_diameter_m") else 0.0
    if blur > pitch_m:
        out.append(
            warning(
                "defocus_blur",
                f"the scene plane is out of focus: geometric blur circle {blur * 1e6:.3g} µm = {blur / pitch_m:.3g} "
                "photosites (set optics.focus_distance_m to the scene distance, or leave it null)",
                blur / pitch_m,
                1.0,
                "photosite pitches",
            )
        )
    n_w = optics.airy_f_number() if optics.kind != "contact" else None
    if n_w is not None:
        lam = _mean_wavelength_nm(responses)
        airy = 2.44 * lam * 1e-9 * n_w
        if airy > 2 * pitch_m:
            how = "simulated (optics.diffraction)" if diffraction else "NOT simulated: set optics.diffraction true"
            out.append(
                warning(
                    "diffraction_limited",
                    f"diffraction-limited optics: Airy disk diameter 2.44·λ·N = {airy * 1e6:.3g} µm "
                    f"at λ = {lam:.0f} nm, N = {n_w:.3g} spans {airy / pitch_m:.3g} pitches; diffraction is {how}",
                    airy / pitch_m,
                    2.0,
                    "photosite pitches",
                )
            )
    scale = getattr(optics, "scene_per_sensor", 1.0)
    half = (0.5 * shape[1] * pitch_m * scale, 0.5 * shape[0] * pitch_m * scale)
    f_scene = scene.max_frequency_cycles_per_m(half)
    if f_scene is not None and f_scene > 0:
        f_sensor = f_scene * scale
        nyquist = 0.5 / pitch_m
        if f_sensor > nyquist:
            out.append(
                warning(
                    "above_nyquist",
                    f"the scene holds detail up to {f_sensor:.4g} cycles/m on the sensor, "
                    f"{f_sensor / nyquist:.3g} × the sensor's Nyquist frequency {nyquist:.4g} cycles/m: it aliases "
                    "(the photosite aperture's own low-pass is in the integral)",
                    f_sensor / nyquist,
                    1.0,
                    "× Nyquist",
                )
            )
    target = getattr(sampling, "target_rel_error", None)
    used = getattr(est, "samples_used", None)
    if target and used is not None and used.size:
        cap = int(used.max())
        mean = np.abs(np.asarray(est.mean, dtype=np.float64)).reshape(used.size, -1).max(axis=1)
        se = np.asarray(est.std_error, dtype=np.float64).reshape(used.size, -1).max(axis=1)
        short = (used >= cap) & (cap >= sampling.max_samples_per_pixel) & ~(se <= target * mean)
        frac = float(np.mean(short))
        if frac > 0:
            out.append(
                warning(
                    "adaptive_cap",
                    f"adaptive sampling stopped at max_samples_per_pixel = {sampling.max_samples_per_pixel} for "
                    f"{frac:.3g} of the photosites before std_error reached {target:g} × |estimate|",
                    frac,
                    0.0,
                    "fraction of photosites",
                )
            )
    return out


def counts_warnings(sensor, electrons: np.ndarray, exposure_s: float, quantity: str) -> list[dict]:
    """Clipping and noise-floor warnings from the expected photoelectrons per photosite (before noise)."""
    out = []
    e = np.asarray(electrons, dtype=np.float64)
    sat = sensor.saturation_e
    clipped = float(np.mean(e >= sat))
    if clipped > 0:
        tense = "are" if quantity in ("collected_electrons", "dn") else "would be (in collected_electrons or dn)"
        out.append(
            warning(
                "clipped",
                f"{clipped:.3g} of the photosites {tense} clipped: expected charge ≥ the saturation charge "
                f"{sat:.6g} e⁻ (full well or the ADC's top code); shorten exposure_s or dim the scene",
                clipped,
                0.0,
                "fraction of photosites",
            )
        )
    k = sensor.conversion_gain_dn_per_e
    sigma_d = math.sqrt(sensor.read_noise_e**2 + sensor.dark_electrons(exposure_s) + 1.0 / (12.0 * k * k))
    floor = float(np.mean(e <= sigma_d))
    if floor > 0:
        out.append(
            warning(
                "noise_floor",
                f"{floor:.3g} of the photosites expect ≤ {sigma_d:.3g} e⁻, the temporal dark noise σ_d (SNR ≤ 1); "
                "lengthen exposure_s or brighten the scene",
                floor,
                0.0,
                "fraction of photosites",
            )
        )
    return out
