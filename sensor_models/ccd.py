"""A CCD imager: box photosites behind a colour filter array, a collection geometry, and the
complete photon-to-digital chain of the EMVA 1288 linear camera model (Release 4.0).

Radiance → photons (what the engine does with this sensor): a grey scene of spectral radiance L
(W·sr⁻¹·m⁻²·nm⁻¹) delivers to a photosite of light-collecting area A (m²), through a cone of
projected solid angle G (sr), during exposure t (s), the expected photoelectrons of class c

    k_c · L,   k_c = A · G · t · ∫ η_c(λ) λ/(h c) dλ          (λ in nm, 1e-9 m per nm)

with G = π/(1 + 4N²) for a collection cone of f-number N (E = πL/(1 + 4N²), the EMVA 1288 reference
simulator's irradiance) and η_c(λ) the quantum efficiency (electrons per photon) of colour-filter
class c.  A = pitch² · F_eff: the fill factor F, raised by a microlens to F_eff = F + ε(1 − F) (ε the
stated microlens efficiency: the fraction of the light falling on the insensitive part of the pixel
that the lens steers into the photodiode).  A microlens also limits the angular acceptance: light
beyond its acceptance half-angle θa is lost, so the effective cone is the narrower of the collection
cone and θa (sin²θ = 1/(1 + 4N²)).

The chain (:meth:`CCD.collect` then :meth:`CCD.read_out`), every stage switchable by
:class:`Electronics`:

1. PRNU: expected photoelectrons × (1 + PRNU·g), g a fixed standard-normal pattern;
2. dark current μd = I_dark(T_ref) · 2^((T − T_ref)/T_d) · t (e⁻), doubling every T_d kelvins;
3. shot noise: Poisson(photoelectrons + μd) — photon and dark shot noise together;
4. DSNU: + DSNU·h e⁻, h a second fixed standard-normal pattern (a zero-mean offset pattern);
5. full well: charge above the well capacity is clipped; with blooming (a CCD without an
   anti-blooming drain) the excess first spills up and down its column, conserving charge until
   the column is full (what reaches the ends of the column drains off);
6. read noise: + Gaussian, σ = read_noise_e (e⁻ rms);
7. gain and ADC: × K (DN/e⁻), + offset (DN), rounded to integers and clipped to [0, 2^b − 1].

So μy = K(η μp + μd) + offset and σy² = K²(σd² + η μp) + σq², σq² = 1/12 DN², σd² = σ_read² + μd
(EMVA 1288 R4.0 linear model), away from the clipping limits.

Fixed patterns (PRNU, DSNU) are seeded by the sensor's ``serial_seed`` alone, never by the capture's
seed: the same sensor shows the same pattern in every capture.  Row r of a pattern comes from its own
random stream keyed by (serial_seed, pattern, r), so a sub-array that starts at the top-left corner
sees exactly the top-left crop of the full sensor's pattern.

Shot noise uses numpy's Poisson generator (the PTRS transformed rejection of Hörmann 1993 for large
means); blooming is the Lindley (1952) recursion of a queue, solved in closed form.

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Janesick, J. R. (2007). *Photon Transfer: DN → λ*. SPIE Press. https://doi.org/10.1117/3.725073

Hörmann, W. (1993). The transformed rejection method for generating Poisson random variables.
*Insurance: Mathematics and Economics*, 12(1), 39–45. https://doi.org/10.1016/0167-6687(93)90997-4

Lindley, D. V. (1952). The theory of queues with a single server. *Mathematical Proceedings of the
Cambridge Philosophical Society*, 48(2), 277–289. https://doi.org/10.1017/S0305004100027638
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.spectra import HC_J_NM, Spectrum, colour_science, flat

if TYPE_CHECKING:  # the request spec imports this module (for the defaults); only the annotation needs it
    from sensor_models.spec import CCDSensor

__all__ = [
    "BAYER",
    "CCD",
    "MONO",
    "Electronics",
    "bloom_columns",
    "ccd_default",
    "cfa_pattern",
    "electronics_default",
    "from_spec",
    "poisson",
    "qe_preset_curves",
]

#: Bayer mosaics, rows top first: photosite (row 0, col 0) gets pattern[0][0].
BAYER = {
    "RGGB": (("R", "G"), ("G", "B")),
    "BGGR": (("B", "G"), ("G", "R")),
    "GRBG": (("G", "R"), ("B", "G")),
    "GBRG": (("G", "B"), ("R", "G")),
}
MONO = (("mono",),)

_PATTERN_CODES = {"prnu": 0x5052, "dsnu": 0x4453}
_PATTERN_CACHE_MAX_VALUES = 1 << 22  # patterns up to 4 M photosites are cached (32 MiB each)


@dataclass(frozen=True)
class Electronics:
    """Which stages of the photon-to-DN chain run (each can be switched off).

    All on: full noisy DN.  All off: K·e + offset, the expected electrons in DN without noise or rounding
    ("noise-free DN"); with the fixed patterns on and the temporal noise off, the sensor's own noise-free DN.
    """

    shot_noise: bool = True
    dark_current: bool = True
    prnu: bool = True
    dsnu: bool = True
    full_well: bool = True
    blooming: bool = True  # acts only on sensors built with ``blooming=True``
    read_noise: bool = True
    quantization: bool = True


def cfa_pattern(cfa: str | Sequence[Sequence[str]]) -> tuple[tuple[str, ...], ...]:
    """The repeating pattern (rows of class names) of ``"mono"``, a Bayer name, or an explicit pattern.

    Raises ValueError for an unknown name or a pattern that does not tile (ragged or empty rows).
    """
    if isinstance(cfa, str):
        if cfa == "mono":
            return MONO
        if cfa in BAYER:
            return BAYER[cfa]
        raise ValueError(f"unknown colour filter array {cfa!r}: use mono, {', '.join(BAYER)} or a list of rows")
    rows = tuple(tuple(str(c) for c in row) for row in cfa)
    if not rows or not rows[0]:
        raise ValueError("the colour filter pattern is empty")
    if any(len(r) != len(rows[0]) for r in rows):
        raise ValueError(f"the colour filter pattern does not tile: every row must have {len(rows[0])} class names")
    return rows


@dataclass(frozen=True, eq=False)
class CCD:
    """CCD sensor parameters (all SI or stated units).

    Parameters
    ----------
    rows, columns : int
    pitch_m : float
        Photosite pitch, m (square pixels).
    fill_factor : float
        Light-sensitive fraction F of the pixel area, (0, 1]; the sensitive area is a centred square of
        side pitch·√F.
    quantum_efficiency : float
        η of the constant-QE class ``"mono"`` (electrons per photon) over ``wavelength_range_nm``.
    wavelength_range_nm : (float, float)
        Band [λ₁, λ₂] (nm) of the constant-QE class (zero outside).
    f_number : float or None
        Collection cone of contact imaging (None: the hemisphere, π sr).  After construction it holds
        the *effective* cone: narrowed to the microlens acceptance angle where that is smaller (the
        requested cone stays in ``contact_f_number``).
    full_well_e : float
        Well capacity, e⁻.
    read_noise_e : float
        Read noise, e⁻ rms.
    dark_current_e_per_s : float
        Mean dark current at ``dark_reference_temperature_c``, e⁻/s per photosite.
    conversion_gain_dn_per_e : float
        System gain K, DN/e⁻.
    offset_dn : float
        Black level added before quantization, DN.
    bit_depth : int
        ADC bits b; output clipped to [0, 2^b − 1].
    cfa : tuple of tuples of str
        Repeating colour-filter pattern (rows of class names, top first).
    qe_curves : tuple of (name, Spectrum)
        η_c(λ) of the named classes (electrons per photon); the class ``"mono"`` defaults to the
        constant ``quantum_efficiency`` over ``wavelength_range_nm``.
    temperature_c, dark_reference_temperature_c : float
        Sensor temperature and the temperature the dark current is quoted at, °C.
    dark_doubling_k : float
        Temperature step (K) over which the dark current doubles.
    prnu_percent : float
        Photo-response non-uniformity: rms of the relative gain pattern, % (EMVA PRNU1288).
    dsnu_e : float
        Dark-signal non-uniformity: rms of the offset pattern, e⁻ (EMVA DSNU1288).
    serial_seed : int
        Identifies one physical sensor: seeds its fixed patterns.
    blooming : bool
        True for a CCD without anti-blooming drain: excess charge spills along the column.
    microlens_efficiency : float or None
        ε of the microlens (None: no microlens); F_eff = F + ε(1 − F) and the aperture becomes the
        whole pixel.
    acceptance_half_angle_deg : float or None
        Microlens acceptance half-angle θa, degrees; light beyond it is lost.
    """

    rows: int
    columns: int
    pitch_m: float
    fill_factor: float = 1.0
    quantum_efficiency: float = 0.6
    wavelength_range_nm: tuple[float, float] = (400.0, 700.0)
    f_number: float | None = 2.8
    full_well_e: float = 20000.0
    read_noise_e: float = 5.0
    dark_current_e_per_s: float = 0.0
    conversion_gain_dn_per_e: float = 0.2
    offset_dn: float = 0.0
    bit_depth: int = 12
    cfa: tuple[tuple[str, ...], ...] = MONO
    qe_curves: tuple[tuple[str, Spectrum], ...] = ()
    temperature_c: float = 20.0
    dark_reference_temperature_c: float = 20.0
    dark_doubling_k: float = 8.0
    prnu_percent: float = 0.0
    dsnu_e: float = 0.0
    serial_seed: int = 0
    blooming: bool = False
    microlens_efficiency: float | None = None
    acceptance_half_angle_deg: float | None = None
    contact_f_number: float | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "cfa", cfa_pattern(self.cfa))
        object.__setattr__(self, "qe_curves", tuple((str(n), s) for n, s in self.qe_curves))
        known = {n for n, _ in self.qe_curves} | {"mono"}
        for name in self.class_names:
            if name not in known:
                raise ValueError(f"colour filter class {name!r} has no quantum-efficiency curve")
        object.__setattr__(self, "contact_f_number", self.f_number)
        if self.acceptance_half_angle_deg is not None:
            s2a = math.sin(math.radians(self.acceptance_half_angle_deg)) ** 2
            if s2a < _sin2_cone(self.f_number):
                object.__setattr__(self, "f_number", math.sqrt(1.0 / s2a - 1.0) / 2.0)

    # ------------------------------------------------------------ geometry
    @property
    def effective_fill_factor(self) -> float:
        """F_eff = F + ε(1 − F) with a microlens of efficiency ε, else F (dimensionless)."""
        if self.microlens_efficiency is None:
            return float(self.fill_factor)
        return float(self.fill_factor + self.microlens_efficiency * (1.0 - self.fill_factor))

    def photosites(self) -> GridPhotosites:
        """The grid; aperture P(x) = the sensitive square (side pitch·√F), or the whole pixel with a
        microlens; ``classes`` = the CFA's repeating array of class indices."""
        side = self.pitch_m if self.microlens_efficiency is not None else self.pitch_m * math.sqrt(self.fill_factor)
        return GridPhotosites(
            self.rows, self.columns, self.pitch_m, self.pitch_m, BoxAperture(side, side), classes=self.cfa_indices
        )

    @property
    def active_area_m2(self) -> float:
        """Light-collecting area per photosite, m²: pitch² · F_eff."""
        return self.pitch_m * self.pitch_m * self.effective_fill_factor

    @property
    def projected_solid_angle_sr(self) -> float:
        """G = π/(1 + 4N²) sr of the effective cone (π for the hemisphere)."""
        return math.pi * _sin2_cone(self.f_number)

    # ------------------------------------------------------------ spectral classes
    @property
    def class_names(self) -> list[str]:
        """Spectral class names indexed by the photosites' class index (order of first appearance)."""
        out: list[str] = []
        for row in self.cfa:
            for name in row:
                if name not in out:
                    out.append(name)
        return out

    @property
    def cfa_indices(self) -> np.ndarray:
        """(rows_period, cols_period) int array of class indices; [0, 0] is photosite (row 0, col 0)."""
        names = self.class_names
        return np.array([[names.index(n) for n in row] for row in self.cfa], dtype=np.int32)

    def class_map(self, shape: tuple[int, int] | None = None) -> np.ndarray:
        """Class index of every photosite of a (rows, columns) array (default: the whole sensor)."""
        r, c = shape if shape is not None else (self.rows, self.columns)
        p = self.cfa_indices
        return np.tile(p, (-(-r // p.shape[0]), -(-c // p.shape[1])))[:r, :c]

    def quantum_efficiency_curves(self) -> list[Spectrum]:
        """η_c(λ) per spectral class (electrons per photon) as :class:`service.engine.spectra.Spectrum`."""
        table = dict(self.qe_curves)
        out = []
        for name in self.class_names:
            out.append(
                table[name] if name in table else flat(self.wavelength_range_nm, self.quantum_efficiency, name="mono")
            )
        return out

    def emva_quantum_efficiency(self, wavelength_nm: float, illumination_f_number: float | None = 8.0) -> np.ndarray:
        """Per-class η as EMVA 1288 measures it (photons counted on the whole pixel area pitch²).

        η_EMVA,c(λ) = η_c(λ) · F_eff · a, with a = min(1, sin²θa / sin²θ_ill) the fraction of the light of a
        uniform disk source of f-number N_ill (sin²θ_ill = 1/(1 + 4N²)) inside the microlens acceptance θa.
        """
        eta = np.array([float(q(wavelength_nm)) for q in self.quantum_efficiency_curves()])
        a = 1.0
        if self.acceptance_half_angle_deg is not None:
            s2a = math.sin(math.radians(self.acceptance_half_angle_deg)) ** 2
            a = min(1.0, s2a / _sin2_cone(illumination_f_number))
        return eta * self.effective_fill_factor * a

    def photons_per_unit_radiance(self, exposure_s: float) -> float:
        """Photons per photosite per exposure for grey radiance 1 W·sr⁻¹·m⁻²·nm⁻¹ over the mono band."""
        l1, l2 = self.wavelength_range_nm
        spectral = (l2 * l2 - l1 * l1) * 0.5 / HC_J_NM
        return self.active_area_m2 * self.projected_solid_angle_sr * exposure_s * spectral

    def electrons_per_unit_radiance(self, exposure_s: float) -> float:
        """Expected photoelectrons of the constant-QE class for grey radiance 1 W·sr⁻¹·m⁻²·nm⁻¹."""
        return self.quantum_efficiency * self.photons_per_unit_radiance(exposure_s)

    # ------------------------------------------------------------ electronics
    @property
    def max_dn(self) -> int:
        """2^b − 1, the ADC's largest code."""
        return (1 << int(self.bit_depth)) - 1

    @property
    def dark_current_at_temperature_e_per_s(self) -> float:
        """I_dark(T) = I_dark(T_ref) · 2^((T − T_ref)/T_d), e⁻/s per photosite."""
        doubling: float = 2.0 ** ((self.temperature_c - self.dark_reference_temperature_c) / self.dark_doubling_k)
        return self.dark_current_e_per_s * doubling

    def dark_electrons(self, exposure_s: float) -> float:
        """Mean dark charge μd (e⁻) collected during ``exposure_s``."""
        return self.dark_current_at_temperature_e_per_s * exposure_s

    @property
    def saturation_e(self) -> float:
        """Charge (e⁻) at which the output clips: the well, or the ADC's top code if that comes first."""
        adc = (self.max_dn - self.offset_dn) / self.conversion_gain_dn_per_e
        return float(min(self.full_well_e, adc))

    def fixed_pattern(self, kind: str, shape: int | Sequence[int]) -> np.ndarray:
        """The sensor's standard-normal fixed pattern ``kind`` ("prnu" or "dsnu") for an array ``shape``.

        2-D (r, c) arrays get rows 0..r−1, columns 0..c−1 of the pattern (the top-left crop); other
        shapes are read as one row of the pattern.  Depends on ``serial_seed`` only.
        """
        dims = (int(shape),) if isinstance(shape, (int, np.integer)) else tuple(int(s) for s in shape)
        r, c = dims if len(dims) == 2 else (1, math.prod(dims))
        return _pattern(int(self.serial_seed), _PATTERN_CODES[kind], r, c).reshape(dims)

    def collect(
        self,
        expected_electrons: np.ndarray,
        exposure_s: float,
        rng: np.random.Generator,
        stages: Electronics = Electronics(),
    ) -> np.ndarray:
        """Collected charge (e⁻) from expected photoelectrons: PRNU, dark current, shot noise, DSNU,
        full well (with blooming along columns, axis 0, for 2-D arrays of a blooming sensor).

        Negative or non-finite expected electrons are rejected by the callers' validation.  The result is
        float64 (whole electrons before DSNU; DSNU is a zero-mean offset, so dark pixels may read < 0).
        """
        e = np.array(expected_electrons, dtype=np.float64)
        if stages.prnu and self.prnu_percent > 0:
            e *= np.maximum(1.0 + 0.01 * self.prnu_percent * self.fixed_pattern("prnu", e.shape), 0.0)
        dark = self.dark_electrons(exposure_s) if stages.dark_current else 0.0
        lam = e + dark
        charge = poisson(rng, lam) if stages.shot_noise else lam
        if stages.dsnu and self.dsnu_e > 0:
            charge += self.dsnu_e * self.fixed_pattern("dsnu", charge.shape)
        if stages.full_well:
            if stages.blooming and self.blooming and charge.ndim == 2:
                charge = bloom_columns(charge, self.full_well_e)
            np.minimum(charge, self.full_well_e, out=charge)
        return charge

    def read_out(
        self, charge_e: np.ndarray, rng: np.random.Generator, stages: Electronics = Electronics()
    ) -> np.ndarray:
        """Digital numbers from collected charge: read noise, gain K, offset, ADC (round, clip)."""
        v = np.array(charge_e, dtype=np.float64)
        if stages.read_noise and self.read_noise_e > 0:
            v += rng.normal(0.0, self.read_noise_e, size=v.shape)
        v *= self.conversion_gain_dn_per_e
        v += self.offset_dn
        if stages.quantization:
            v = np.floor(v + 0.5)
            np.clip(v, 0.0, float(self.max_dn), out=v)
        return v


def _field_default(cls: type, name: str) -> Any:
    """The default value of dataclass field ``name`` of ``cls`` (KeyError if it has none)."""
    for fl in dataclasses.fields(cls):
        if fl.name == name and fl.default is not dataclasses.MISSING:
            return fl.default
    raise KeyError(f"{cls.__name__}.{name} has no default")


def ccd_default(name: str) -> Any:
    """The default of :class:`CCD` field ``name`` (in the field's units).  The request specification
    (:class:`sensor_models.spec.CCDSensor`) takes its defaults from here, so the two cannot drift apart."""
    return _field_default(CCD, name)


def electronics_default(name: str) -> bool:
    """The default of :class:`Electronics` switch ``name`` (the request's ``ElectronicsSpec`` reads it)."""
    value: bool = _field_default(Electronics, name)
    return value


def _sin2_cone(f_number: float | None) -> float:
    """sin²θ of the half-angle of a cone of f-number N: 1/(1 + 4N²) (1 for the hemisphere, None)."""
    if f_number is None:
        return 1.0
    return 1.0 / (1.0 + 4.0 * f_number * f_number)


@functools.lru_cache(maxsize=8)
def _cached_pattern(seed: int, code: int, rows: int, cols: int) -> np.ndarray:
    out = _make_pattern(seed, code, rows, cols)
    out.flags.writeable = False
    return out


def _make_pattern(seed: int, code: int, rows: int, cols: int) -> np.ndarray:
    out = np.empty((rows, cols))
    for r in range(rows):
        out[r] = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, code, r]))).standard_normal(cols)
    return out


def _pattern(seed: int, code: int, rows: int, cols: int) -> np.ndarray:
    if rows * cols <= _PATTERN_CACHE_MAX_VALUES:
        return _cached_pattern(seed, code, rows, cols)
    return _make_pattern(seed, code, rows, cols)


def bloom_columns(charge: np.ndarray, capacity: float) -> np.ndarray:
    """Blooming: charge above ``capacity`` spills up and down its column (axis 0), conserving charge.

    Each over-full pixel keeps ``capacity`` and sends half its excess up (⌊e/2⌋) and half down; moving
    charge fills the first pixels with room on its way and passes through full ones; what reaches the
    end of a column drains off.  The up-going flow is resolved first, then the down-going flow.  Each
    sweep is the Lindley recursion C_k = max(C_{k−1} + s_k − a_k, 0) (outflow C, source s, room a),
    solved in closed form, C_k = S_k − min(0, S_0..S_k) with S the running sum of s − a, so all columns
    are done at once.  Sources are first capped at twice the column's total room (the rest drains anyway),
    which keeps the sums far from float64 round-off for huge charges.
    """
    q = np.array(charge, dtype=np.float64)
    over = q > capacity
    cols = np.nonzero(over.any(axis=0))[0]
    if cols.size == 0:
        return q
    sub = q[:, cols]
    excess = np.maximum(sub - capacity, 0.0)
    base = np.minimum(sub, capacity)
    room = np.sum(capacity - base, axis=0, keepdims=True)
    excess = np.minimum(excess, 2.0 * room + 2.0)  # each half still fills the whole column
    up = np.floor(0.5 * excess)
    down = excess - up
    base = _sweep(base[::-1], up[::-1], capacity)[::-1]
    base = _sweep(base, down, capacity)
    q[:, cols] = np.minimum(base, capacity)
    return q


def _sweep(base: np.ndarray, src: np.ndarray, capacity: float) -> np.ndarray:
    """One directional flow along axis 0 (in index order): returns the new contents."""
    x = src - (capacity - base)
    s = np.cumsum(x, axis=0)
    out = s - np.minimum.accumulate(np.minimum(s, 0.0), axis=0)
    prev = np.vstack([np.zeros((1,) + out.shape[1:]), out[:-1]])
    new: np.ndarray = base + (prev + src - out)
    return new


def poisson(rng: np.random.Generator, lam: np.ndarray) -> np.ndarray:
    """Poisson draws as float64: exact (numpy's PTRS, O(1) per draw) up to 1e15, normal beyond (relative
    error of the approximation < 1e-7 there); never overflows (numpy refuses means above ~9.2e18).

    Negative or non-finite means are rejected by the callers' validation.
    """
    lam = np.asarray(lam, dtype=np.float64)
    big = lam > 1e15
    out = np.empty_like(lam)
    small = ~big
    out[small] = rng.poisson(lam[small])
    if np.any(big):
        lb = lam[big]
        out[big] = np.round(lb + np.sqrt(lb) * rng.standard_normal(lb.shape))
    return out


# ---------------------------------------------------------------- from a request spec
def qe_preset_curves(name: str, peak: float | dict[str, float]) -> dict[str, Spectrum]:
    """colour-science's measured camera sensitivities (``colour.MSDS_CAMERA_SENSITIVITIES[name]``) as
    η curves R, G, B.  The data are relative (each channel peaks at 1); each channel is scaled so its
    peak is ``peak`` (a float, or a dict per class), electrons per photon."""
    colour = colour_science()
    m = colour.MSDS_CAMERA_SENSITIVITIES[name]
    w = np.asarray(m.wavelengths, dtype=np.float64)
    v = np.nan_to_num(np.asarray(m.values, dtype=np.float64), nan=0.0)
    out = {}
    for i, label in enumerate(m.labels):
        cls = {"red": "R", "green": "G", "blue": "B"}.get(str(label).lower(), str(label))
        p = peak[cls] if isinstance(peak, dict) else peak
        col = np.clip(v[:, i], 0.0, None)
        out[cls] = Spectrum(w, col / col.max() * float(p), name=f"{name} [{label}] × {float(p):g}")
    return out


def from_spec(spec: CCDSensor) -> CCD:
    """The engine's CCD from a validated :class:`sensor_models.spec.CCDSensor`."""
    curves: dict[str, Spectrum] = {}
    if spec.qe_preset is not None:
        assert spec.qe_peak is not None  # the spec requires qe_peak with qe_preset
        curves.update(qe_preset_curves(spec.qe_preset, spec.qe_peak))
    for name, c in (spec.qe_curves or {}).items():
        curves[name] = Spectrum(
            np.asarray(c.wavelengths_nm, dtype=np.float64), np.asarray(c.values, dtype=np.float64), name=name
        )
    ml = spec.microlens
    acceptance = None
    if ml is not None:
        acceptance = ml.acceptance_half_angle_deg
        if ml.acceptance_f_number is not None:
            acceptance = math.degrees(math.asin(math.sqrt(_sin2_cone(ml.acceptance_f_number))))
    return CCD(
        rows=spec.rows,
        columns=spec.columns,
        pitch_m=spec.pitch_m,
        fill_factor=spec.fill_factor,
        quantum_efficiency=spec.quantum_efficiency,
        wavelength_range_nm=spec.wavelength_range_nm,
        f_number=spec.f_number,
        full_well_e=spec.full_well_e,
        read_noise_e=spec.read_noise_e,
        dark_current_e_per_s=spec.dark_current_e_per_s,
        conversion_gain_dn_per_e=spec.conversion_gain_dn_per_e,
        offset_dn=spec.offset_dn,
        bit_depth=spec.bit_depth,
        cfa=cfa_pattern(spec.cfa),
        qe_curves=tuple(curves.items()),
        temperature_c=spec.temperature_c,
        dark_reference_temperature_c=spec.dark_reference_temperature_c,
        dark_doubling_k=spec.dark_doubling_k,
        prnu_percent=spec.prnu_percent,
        dsnu_e=spec.dsnu_e,
        serial_seed=spec.serial_seed,
        blooming=spec.blooming,
        microlens_efficiency=None if ml is None else ml.efficiency,
        acceptance_half_angle_deg=acceptance,
    )
