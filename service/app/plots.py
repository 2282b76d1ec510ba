"""Figures (PNG) of sampling patterns, filters, aliasing decompositions, cone mosaics and EMVA 1288
characterizations.

Matplotlib's object API only (:class:`matplotlib.figure.Figure`, no pyplot state), so figures are
thread-safe: the service draws them on several threads at once.  Matplotlib is imported when this module
is, and this module only when a figure is asked for.
"""

from __future__ import annotations

import io
import math

import numpy as np
from matplotlib.figure import Figure

from sensor_models.characterization import QUANTIZATION_VAR_DN2
from sensor_models.retina import ConeMosaic
from sensor_models.retina_output import mosaic_picture
from service.engine.analysis import Aliasing, Pattern, Spectrum

__all__ = [
    "aliasing_figure_png",
    "characterization_figure_png",
    "filter_figure_png",
    "mosaic_figure_png",
    "pattern_figure_png",
]


def pattern_figure_png(pattern: Pattern, spectrum: Spectrum) -> bytes:
    """PNG: the points, the 2-D periodogram (log scale) and its radial mean."""
    fig = Figure(figsize=(12, 4), dpi=90)
    a, b, c = fig.subplots(1, 3)
    pts = pattern.points
    a.scatter(pts[:, 0], pts[:, 1], s=max(0.2, 40.0 / math.sqrt(max(1, len(pts)))), c="k", linewidths=0)
    a.set_xlim(0, 1)
    a.set_ylim(0, 1)
    a.set_aspect("equal")
    a.set_title(f"{pattern.sampler}: {len(pts)} points")
    fm = spectrum.f_max
    img = np.log10(np.maximum(spectrum.image, 1e-3))
    b.imshow(img, origin="lower", extent=(-fm - 0.5, fm + 0.5, -fm - 0.5, fm + 0.5), cmap="magma", vmin=-2, vmax=1)
    b.set_title("log10 periodogram P(f)")
    b.set_xlabel("f_x (cycles per unit)")
    b.set_ylabel("f_y")
    k = spectrum.frequencies_nyquist[1:]
    c.plot(k, spectrum.radial_mean[1:], "k-")
    c.axhline(1.0, color="0.6", lw=0.8, ls="--")
    c.set_xlabel("|f| / (√N / 2)")
    c.set_ylabel("radial mean of P")
    c.set_title("radially averaged power")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def filter_figure_png(desc: dict) -> bytes:
    """PNG: h(x) and H(f) of a :func:`describe_filter` result."""
    fig = Figure(figsize=(10, 4), dpi=90)
    a, b = fig.subplots(1, 2)
    a.plot(desc["x"], desc["values"], "k-")
    a.axhline(0, color="0.6", lw=0.8)
    a.set_xlabel("x (samples)")
    a.set_title(f"{desc['name']} {desc['parameters']}")
    b.plot(desc["frequencies"], desc["response"], "k-")
    b.axvline(0.5, color="r", lw=0.8, ls="--", label="Nyquist")
    b.axhline(0, color="0.6", lw=0.8)
    b.set_xlabel("f (cycles per sample)")
    b.set_title("frequency response H(f)")
    b.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def aliasing_figure_png(res: Aliasing) -> bytes:
    """PNG: reconstruction, band-limited reference, prealiasing, postaliasing and blur images."""
    fig = Figure(figsize=(15, 3.6), dpi=80)
    axes = fig.subplots(1, 5)
    e = res.energies
    panels = [
        ("reconstruction", "reconstruction g"),
        ("reference", "band-limited reference"),
        ("prealiasing", f"prealiasing (ms {e['prealiasing']:.3g})"),
        ("postaliasing", f"postaliasing (ms {e['postaliasing']:.3g})"),
        ("blur", f"passband error (ms {e['blur']:.3g})"),
    ]
    lim = max(1e-12, float(np.max(np.abs(res.images["reference"]))))
    for ax, (key, title) in zip(axes, panels):
        ax.imshow(res.images[key], cmap="gray", vmin=-lim, vmax=lim, interpolation="nearest")
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(
        f"{res.filter['name']} {res.filter['parameters']}: {res.sample_grid[0]}×{res.sample_grid[1]} → "
        f"{res.output_grid[0]}×{res.output_grid[1]}, total error ms {e['total_error']:.3g}",
        fontsize=10,
    )
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def mosaic_figure_png(mosaic: ConeMosaic, spectrum, span_mm: float) -> bytes:
    """PNG: the mosaic (apertures coloured by type) beside its radially averaged power spectrum."""
    cones = {
        "x_m": mosaic.x_m,
        "y_m": mosaic.y_m,
        "type": mosaic.types,
        "aperture_diameter_m": mosaic.aperture_diameter_m,
    }
    fig = Figure(figsize=(13, 4.2))
    ax = fig.subplots(1, 3)
    ax[0].imshow(np.clip(mosaic_picture(cones, np.ones(mosaic.count)), 0, 1))
    ax[0].set_title(f"{mosaic.count} cones (L red, M green, S blue)")
    ax[0].axis("off")
    img = np.log10(np.maximum(np.asarray(spectrum.image), 1e-3))
    f = spectrum.f_max / span_mm
    ax[1].imshow(img, extent=[-f, f, -f, f], origin="lower", cmap="magma")
    ax[1].set_title("log₁₀ periodogram")
    ax[1].set_xlabel("cycles/mm")
    k = np.asarray(spectrum.frequencies) / span_mm
    ax[2].plot(k[1:], np.asarray(spectrum.radial_mean)[1:])
    ax[2].axhline(1.0, color="grey", lw=0.5)
    ax[2].set_xlabel("cycles/mm on the retina")
    ax[2].set_ylabel("radial mean power")
    ax[2].set_title("radially averaged")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    return buf.getvalue()


def characterization_figure_png(result: dict) -> bytes:
    """PNG: the photon-transfer curve (σy² − σy.dark² against μy − μy.dark, with the fit K and the
    saturation point) and the SNR curve (against μp, log–log, with the EMVA model) of every channel."""
    fig = Figure(figsize=(11, 4.5), dpi=100)
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    colours = {"R": "tab:red", "G": "tab:green", "B": "tab:blue"}
    for i, ch in enumerate(result["channels"]):
        col = colours.get(ch["channel"], f"C{i}")
        pt, f = ch["photon_transfer"], ch["figures"]
        mu_p = np.array(pt["mu_p_photons"])
        x = np.array(pt["mean_dn"]) - pt["dark_mean_dn"]
        y = np.array(pt["variance_dn2"]) - pt["dark_variance_dn2"]
        K = f["system_gain_dn_per_e"]
        lab = f"{ch['channel']} @ {ch['wavelength_nm']:g} nm"
        ax1.plot(x, y, ".", color=col, ms=4, label=f"{lab}: data")
        i0, i1 = pt["fit_indices"]
        xf = np.array([0.0, x[i1]])
        ax1.plot(xf, K * xf, "-", color=col, lw=1, label=f"fit K = {K:.4g} DN/e⁻")
        s = pt["saturation_index"]
        ax1.plot([x[s]], [y[s]], "o", mfc="none", color=col, ms=9, label="saturation")
        sig = np.sqrt(np.maximum(np.array(pt["variance_dn2"]), 1e-300))
        good = (mu_p > 0) & (x > 0) & (np.arange(mu_p.size) <= s)  # beyond saturation SNR is meaningless
        ax2.loglog(mu_p[good], x[good] / sig[good], ".", color=col, ms=4, label=f"{lab}: measured")
        eta, sd = f["quantum_efficiency"], f["temporal_dark_noise_e"]
        mp = np.logspace(math.log10(max(mu_p[good].min(), 1e-3)), math.log10(f["saturation_irradiation_photons"]), 200)
        snr = eta * mp / np.sqrt(sd**2 + QUANTIZATION_VAR_DN2 / K**2 + eta * mp)
        ax2.loglog(mp, snr, "-", color=col, lw=1, label=f"model η = {eta:.3g}, σd = {sd:.3g} e⁻")
    ax1.set_xlabel("μy − μy.dark [DN]")
    ax1.set_ylabel("σ²y − σ²y.dark [DN²]")
    ax1.set_title("Photon transfer (EMVA 1288)")
    ax1.legend(fontsize=7)
    ax1.grid(alpha=0.3)
    ax2.set_xlabel("μp [photons/pixel]")
    ax2.set_ylabel("SNR")
    ax2.set_title("Signal-to-noise ratio")
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3, which="both")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()
