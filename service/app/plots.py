"""Figures (PNG) of sampling patterns, filters, aliasing decompositions, cone mosaics, EMVA 1288
characterizations, captures (true colour or false colour with a colour bar, a scale bar in µm, optional axes;
the standard-error map), retina captures (L/M/S legend and scale bar) and the image-quality metrics (e-SFR,
SNR and photon transfer, ColorChecker ΔE2000).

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
    "capture_figure",
    "capture_figure_png",
    "characterization_figure_png",
    "color_checker_figure_png",
    "retina_figure_png",
    "sfr_figure_png",
    "snr_figure_png",
    "filter_figure",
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
    b.set_xlabel("f_x (cycles per unit length)")
    b.set_ylabel("f_y (cycles per unit length)")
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
    return _png(filter_figure(desc))


def filter_figure(desc: dict) -> Figure:
    """The figure of :func:`filter_figure_png`: a title naming the filter and its parameters, both panels with
    axis labels and units."""
    fig = Figure(figsize=(10, 4), dpi=90)
    a, b = fig.subplots(1, 2)
    a.plot(desc["x"], desc["values"], "k-")
    a.axhline(0, color="0.6", lw=0.8)
    a.set_xlabel("x (samples)")
    a.set_ylabel("h(x) (1/samples)")
    a.set_title("impulse response h(x)")
    params = ", ".join(f"{k} = {v:g}" for k, v in desc["parameters"].items() if v is not None)
    fig.suptitle(f"{desc['name']} filter" + (f" ({params})" if params else ""), fontsize=11)
    b.plot(desc["frequencies"], desc["response"], "k-")
    b.axvline(0.5, color="r", lw=0.8, ls="--", label="Nyquist")
    b.axhline(0, color="0.6", lw=0.8)
    b.set_xlabel("f (cycles per sample)")
    b.set_ylabel("H(f)")
    b.set_title("frequency response H(f)")
    b.legend()
    fig.tight_layout()
    return fig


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
    ax[1].set_xlabel("f_x (cycles/mm on the retina)")
    ax[1].set_ylabel("f_y (cycles/mm)")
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


# ==================================================================================== captures
def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def _nice_length_um(span_um: float) -> float:
    """A round scale-bar length (1, 2 or 5 × 10ⁿ µm) near a fifth of ``span_um``."""
    target = max(span_um / 5.0, 1e-9)
    e = math.floor(math.log10(target))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**e >= target:
            return m * 10**e
    return 10.0 ** (e + 1)


def _scale_bar(ax, width_px: int, height_px: int, um_per_px: float, color: str = "white") -> None:
    """A scale bar in µm at the lower left of an image axes (image coordinates: pixels)."""
    length_um = _nice_length_um(width_px * um_per_px)
    length_px = length_um / um_per_px
    x0, y0 = 0.05 * width_px, height_px - 0.06 * height_px - 0.5
    ax.plot([x0, x0 + length_px], [y0, y0], "-", color=color, lw=3, solid_capstyle="butt")
    ax.text(
        x0 + length_px / 2,
        y0 - 0.025 * height_px,
        f"{length_um:g} µm",
        color=color,
        ha="center",
        va="bottom",
        fontsize=9,
        bbox={"facecolor": "black" if color == "white" else "white", "alpha": 0.4, "lw": 0, "pad": 1},
    )


def capture_figure_png(
    image: np.ndarray,
    pitch_m: float,
    title: str,
    units: str,
    *,
    rgb: bool = False,
    axes: bool = False,
    cmap: str = "viridis",
) -> bytes:
    """A capture as a figure: a true-colour picture (``rgb``: 8-bit or [0, 1] (rows, columns, 3)) or false colour
    with a colour bar in ``units``; a scale bar in µm on the sensor; axes in µm when ``axes``."""
    return _png(capture_figure(image, pitch_m, title, units, rgb=rgb, axes=axes, cmap=cmap))


def capture_figure(
    image: np.ndarray,
    pitch_m: float,
    title: str,
    units: str,
    *,
    rgb: bool = False,
    axes: bool = False,
    cmap: str = "viridis",
) -> Figure:
    """The figure of :func:`capture_figure_png`."""
    img = np.asarray(image)
    h, w = img.shape[:2]
    um = pitch_m * 1e6
    aspect = w / max(h, 1)
    fig = Figure(figsize=(min(13.0, max(4.5, 1.2 + 4.6 * aspect + (0 if rgb else 1.4))), 5.2), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    if axes:
        extent = (-w / 2 * um, w / 2 * um, -h / 2 * um, h / 2 * um)
    else:
        extent = (-0.5, w - 0.5, h - 0.5, -0.5)
    if rgb:
        ax.imshow(img, interpolation="nearest", extent=extent)
    else:
        v = np.asarray(img, dtype=np.float64)
        finite = v[np.isfinite(v)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if hi <= lo:
            hi = lo + (abs(lo) or 1.0) * 1e-6
        im = ax.imshow(v, interpolation="nearest", cmap=cmap, vmin=lo, vmax=hi, extent=extent)
        cb = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        cb.set_label(units, fontsize=8)
    if axes:
        ax.set_xlabel("x on the sensor (µm)")
        ax.set_ylabel("y on the sensor (µm)")
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        _scale_bar(ax, w, h, um)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def retina_figure_png(picture: np.ndarray, span_m: float, title: str, counts: tuple[int, int, int]) -> bytes:
    """The cone mosaic picture (linear RGB, rows top first, ``span_m`` wide on the retina) with an L/M/S legend and a
    scale bar in µm."""
    from matplotlib.patches import Patch  # noqa: PLC0415  (matplotlib, imported with the figure)

    h, w = picture.shape[:2]
    fig = Figure(figsize=(6.4, 6.0), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(np.clip(picture, 0, 1) ** (1 / 2.2), interpolation="nearest")
    ax.set_xticks([])
    ax.set_yticks([])
    _scale_bar(ax, w, h, span_m * 1e6 / w)
    handles = [
        Patch(color=c, label=f"{n} cones ({k})")
        for c, n, k in zip(("#e8382f", "#3cb043", "#3b5bdb"), ("L", "M", "S"), counts)
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.7)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _png(fig)


# ==================================================================================== image-quality metrics
def sfr_figure_png(sfr, reference: np.ndarray | None = None, reference_name: str | None = None) -> bytes:
    """ESF, LSF and MTF of an e-SFR (with MTF50, Nyquist and a closed-form reference when given)."""
    fig = Figure(figsize=(13, 4.2), dpi=100)
    a, b, c = fig.subplots(1, 3)
    a.plot(sfr.distance_px, sfr.esf, "k-", lw=1)
    a.set_xlabel("distance from the edge (pixels)")
    a.set_ylabel("signal (image units)")
    a.set_title("edge spread function")
    b.plot(sfr.distance_px, sfr.lsf, "k-", lw=1)
    b.set_xlabel("distance from the edge (pixels)")
    b.set_ylabel("d(signal)/dx (per pixel)")
    b.set_title("line spread function")
    c.plot(sfr.frequencies_cy_px, sfr.mtf, "k-", lw=1.5, label="e-SFR")
    if reference is not None:
        c.plot(sfr.frequencies_cy_px, reference, "--", color="tab:blue", lw=1, label="box photosite |sinc|")
    c.axvline(0.5, color="tab:red", lw=0.8, ls=":", label=f"Nyquist: MTF {sfr.mtf_nyquist:.3f}")
    if sfr.mtf50_cy_px is not None:
        c.axhline(0.5, color="0.6", lw=0.6)
        c.plot([sfr.mtf50_cy_px], [0.5], "o", color="tab:orange", label=f"MTF50 = {sfr.mtf50_cy_px:.3f} cy/px")
    c.set_xlim(0, float(sfr.frequencies_cy_px.max()))
    c.set_ylim(0, 1.05)
    c.set_xlabel("spatial frequency (cycles/pixel)")
    c.set_ylabel("MTF")
    c.set_title(f"MTF (edge {abs(sfr.edge_angle_deg):.1f}° from {sfr.orientation})")
    c.legend(fontsize=8)
    c.grid(alpha=0.3)
    if sfr.pitch_m is not None:
        top = c.secondary_xaxis("top", functions=(lambda f: f / (sfr.pitch_m * 1e3), lambda m: m * sfr.pitch_m * 1e3))
        top.set_xlabel("cycles/mm on the sensor", fontsize=8)
    fig.suptitle("ISO 12233 slanted-edge e-SFR", fontsize=11)
    fig.tight_layout()
    return _png(fig)


def snr_figure_png(body: dict) -> bytes:
    """Photon transfer (temporal variance against mean, dark subtracted) and SNR against expected electrons."""
    pts = body["points"]
    fig = Figure(figsize=(11, 4.5), dpi=100)
    a, b = fig.subplots(1, 2)
    x = np.array([p["mean_dn"] - p["dark_mean_dn"] for p in pts])
    y = np.array([p["temporal_variance_dn2"] - p["dark_temporal_variance_dn2"] for p in pts])
    a.plot(x, y, "o", color="k", ms=4, label="patches")
    k = body["photon_transfer"]["system_gain_dn_per_e_fit"]
    if k is not None and x.size:
        xf = np.array([0.0, float(x.max())])
        a.plot(xf, k * xf, "-", color="tab:blue", lw=1, label=f"fit K = {k:.4g} DN/e⁻")
    a.set_xlabel("μy − μy.dark (DN)")
    a.set_ylabel("σ²y − σ²y.dark (DN²)")
    a.set_title("photon transfer")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    e = np.array([p["expected_electrons"] for p in pts])
    snr = np.array([np.nan if p["snr"] is None else p["snr"] for p in pts])
    model = np.array([np.nan if p["model_snr"] is None else p["model_snr"] for p in pts])
    good = e > 0
    b.loglog(e[good], snr[good], "o", color="k", ms=4, label="measured (mean / temporal std)")
    order = np.argsort(e[good])
    b.loglog(e[good][order], model[good][order], "-", color="tab:orange", lw=1, label="EMVA 1288 model")
    b.set_xlabel("expected photoelectrons μe (e⁻)")
    b.set_ylabel("SNR")
    b.set_title(f"SNR over {body['repeats']} repeated captures")
    b.legend(fontsize=8)
    b.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return _png(fig)


def color_checker_figure_png(body: dict, chart: np.ndarray, truth: np.ndarray) -> bytes:
    """The rendered chart beside the true patch colours, with ΔE2000 per patch."""
    fig = Figure(figsize=(12, 4.6), dpi=100)
    a, b = fig.subplots(1, 2)
    a.imshow(chart, interpolation="nearest")
    a.set_title("rendered by the pipeline", fontsize=10)
    a.set_xticks([])
    a.set_yticks([])
    b.imshow(truth.reshape(4, 6, 3), interpolation="nearest")
    for p in body["patches"]:
        r, c = divmod(p["index"], 6)
        lum = sum(p["true_srgb_8bit"]) / 3
        b.text(c, r, f"{p['delta_e2000']:.2f}", ha="center", va="center", fontsize=9, color="k" if lum > 110 else "w")
    b.set_title("true colours, ΔE2000 of the rendering", fontsize=10)
    b.set_xticks([])
    b.set_yticks([])
    fig.suptitle(
        f"ColorChecker under {body['illuminant']}: ΔE2000 mean {body['delta_e2000_mean']:.2f}, "
        f"max {body['delta_e2000_max']:.2f}",
        fontsize=11,
    )
    fig.tight_layout()
    return _png(fig)
