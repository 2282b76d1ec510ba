"""Documented sensor presets: parameters from public measurements and datasheets (sources per value).

Each preset is a plain dict of :class:`sensor_models.spec.CCDSensor` fields; a request
``{"preset": NAME, ...overrides}`` merges the preset under the overrides.  Values not found in a
public source are marked *assumed* in ``assumptions`` (and in docs/presets.md); they are
chosen to be typical and to keep the EMVA 1288 measurement conditions (dark signal above 0 DN, the
ADC covering the well or stated otherwise).

This module imports nothing from the specs (they import it).

References
----------
Buil, C. (n.d.). Parameters of CCD and CMOS cameras. http://www.astrosurf.com/buil/cameras/index.html
(KAF-3200ME measured in a QSI 532 camera).

Berry, R. (n.d.). Properties of the KAF-3200ME image sensor.
http://wvi.com/~rberry/astronomy/qsitesting/kaf3200me.htm

Droege, T. (1996). TASS Technical Note 18. http://www.tass-survey.org/tass/technotes/tn0018.html (the
KAF-0400's dark current doubling every 5 °C).

Farrell, J. E., Catrysse, P. B. & Wandell, B. A. (2012). Digital camera simulation. *Applied Optics*,
51(4), A80–A90. https://doi.org/10.1364/AO.51.000A80 (ISETCam; ``sensor/models/sensorIMX363.m`` of
https://github.com/ISET/isetcam).

Herb, F. (2016). Sony Exmor Sensoren: Datenblattrekonstruktion IMX157. fhotolab.fherb.de (quoting the
IMX174's EMVA 1288 data).

Point Grey Research (n.d.). Sony Pregius global shutter CMOS imaging performance (white paper; IMX174
EMVA 1288 results).

European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, get_args

__all__ = ["IMX174", "IMX363", "KAF3200ME", "PRESETS", "PRESET_NAMES", "Preset", "PresetName"]

#: The preset names (a Literal, so that the request spec's ``preset`` field is typed); every preset below
#: uses one and :data:`PRESETS` holds each exactly once (checked at import).
PresetName = Literal["kaf3200me", "imx363", "imx174"]


@dataclass(frozen=True)
class Preset:
    """A named sensor: its parameters (CCDSensor fields), what it stands for, and where values come from."""

    name: PresetName
    category: str
    description: str
    sources: tuple[str, ...]
    assumptions: tuple[str, ...]
    parameters: dict[str, Any] = field(default_factory=dict)


KAF3200ME = Preset(
    name="kaf3200me",
    category="scientific CCD (cooled, monochrome, full frame)",
    description=(
        "Kodak KAF-3200ME full-frame CCD (microlensed, 2184 × 1472, 6.8 µm) as measured by C. Buil: "
        "1.41 e⁻/ADU, read noise 12.6 e⁻, dark current 0.08 e⁻/s/px at 0 °C, QE 79 % at 656 nm, full well "
        "about 70 000 e⁻; QE curve from the published points 60 % at 400 nm, 80 % at 600 nm, 60 % at 760 nm. "
        "Cooled to −10 °C. Non-anti-blooming: saturated stars bloom along columns."
    ),
    sources=(
        "C. Buil, 'Parameters of CCD and CMOS cameras' (www.astrosurf.com/buil/cameras/index.html), "
        "KAF-3200ME in a QSI 532 camera: gain 1.413 e⁻/ADU, read noise 12.6 e⁻, dark signal 0.080 e⁻/s/pixel "
        "at 0 °C, QE 79 % at 656.3 nm, apparent charge capacity 70 000 e⁻, 16-bit coding",
        "R. Berry, 'Properties of the KAF-3200ME Image Sensor' (wvi.com/~rberry/astronomy/qsitesting/"
        "kaf3200me.htm), citing Kodak's KAF-3200E/ME performance specification: QE ~60 % at 400 nm, ~80 % at "
        "600 nm, ~60 % at 760 nm; 2184 × 1472 pixels of 6.8 µm",
        "Dark-current doubling 5 K: the 'double every 5 C rule' of the Kodak KAF-0400 (same Kodak full-frame "
        "family), T. Droege, TASS Technical Note 18 (1996), www.tass-survey.org/tass/technotes/tn0018.html",
    ),
    assumptions=(
        "temperature −10 °C (a typical thermo-electric set point)",
        "offset 1000 DN, 16-bit ADC",
        "PRNU 1 %, DSNU 2 e⁻",
        "blooming on (no anti-blooming gate; check the Kodak specification for the exact variant)",
        "QE piecewise linear between the published points, zero outside 400–760 nm",
    ),
    parameters=dict(
        rows=1472,
        columns=2184,
        pitch_m=6.8e-6,
        fill_factor=1.0,
        quantum_efficiency=0.79,
        wavelength_range_nm=(400.0, 760.0),
        qe_curves={"mono": {"wavelengths_nm": [400.0, 600.0, 656.0, 760.0], "values": [0.60, 0.80, 0.79, 0.60]}},
        cfa="mono",
        full_well_e=70000.0,
        read_noise_e=12.6,
        dark_current_e_per_s=0.08,
        dark_reference_temperature_c=0.0,
        temperature_c=-10.0,
        dark_doubling_k=5.0,
        conversion_gain_dn_per_e=1.0 / 1.41,
        offset_dn=1000.0,
        bit_depth=16,
        prnu_percent=1.0,
        dsnu_e=2.0,
        blooming=True,
    ),
)

IMX363 = Preset(
    name="imx363",
    category="consumer colour sensor (smartphone, Bayer RGGB)",
    description=(
        "Sony IMX363-like smartphone sensor as ISETCam models it (sensorIMX363.m): 4032 × 3024, 1.4 µm, "
        "Bayer RGGB, well 6000 e⁻, read noise 5 e⁻, PRNU 0.7 %, DSNU 0, dark current 0, 10-bit ADC, black "
        "level 64 DN, white level 1023 DN.  At unity analog gain (ISETCam's ISO 55) the 1023-DN swing spans "
        "the 6000 e⁻ well, K = 1023/6000 DN/e⁻, so the ADC clips first, at (1023 − 64)/K ≈ 5625 e⁻.  Spectral "
        "QE: colour-science's measured Nikon 5100 (NPL) sensitivities, which are relative, scaled to a peak "
        "QE of 0.6 per channel."
    ),
    sources=(
        "ISETCam sensor/models/sensorIMX363.m (ISET/isetcam on GitHub): size, pixel size, well capacity, read "
        "noise, PRNU 0.7 %, DSNU 0, dark voltage 0, 10 bit, black level 64, white level 1023, bayer-rggb "
        "(ISETCam: Farrell, Catrysse & Wandell 2012, 'Digital camera simulation', Applied Optics 51(4), A80–A90, "
        "doi:10.1364/AO.51.000A80)",
        "colour-science 0.4.7 colour.MSDS_CAMERA_SENSITIVITIES['Nikon 5100 (NPL)'] (relative spectral "
        "sensitivities, 380–780 nm)",
    ),
    assumptions=(
        "unity analog gain (ISETCam's isounitygain 55): K = 1023/6000 DN/e⁻",
        "peak QE 0.6 in every channel (the Nikon data are normalised per channel; IMX363's own curves are not public)",
        "temperature 25 °C (dark current is 0, so it does not matter)",
    ),
    parameters=dict(
        rows=3024,
        columns=4032,
        pitch_m=1.4e-6,
        fill_factor=1.0,
        quantum_efficiency=0.6,
        wavelength_range_nm=(380.0, 780.0),
        cfa="RGGB",
        qe_preset="Nikon 5100 (NPL)",
        qe_peak=0.6,
        full_well_e=6000.0,
        read_noise_e=5.0,
        dark_current_e_per_s=0.0,
        dark_reference_temperature_c=25.0,
        temperature_c=25.0,
        dark_doubling_k=8.0,
        conversion_gain_dn_per_e=1023.0 / 6000.0,
        offset_dn=64.0,
        bit_depth=10,
        prnu_percent=0.7,
        dsnu_e=0.0,
        blooming=False,
    ),
)

IMX174 = Preset(
    name="imx174",
    category="fast machine-vision sensor (global-shutter CMOS, monochrome)",
    description=(
        "Sony IMX174 (Pregius, 1920 × 1200, 5.86 µm) with the EMVA 1288 results Point Grey published for it, "
        "as quoted by fhotolab.fherb.de: QE 77 % at 525 nm, temporal dark noise 6.83 e⁻, saturation capacity "
        "32 691 e⁻, 0.51 e⁻ per 16-bit DN (12-bit ADC: K = 1/(16 · 0.51) DN/e⁻).  QE held at 0.77 over "
        "400–700 nm."
    ),
    sources=(
        "fhotolab.fherb.de, 'Sony Exmor Sensoren: Datenblattrekonstruktion IMX157' (2016), quoting the IMX174 "
        "EMVA 1288 data: 5.86 µm, saturation 32 691 e⁻, temporal dark noise 6.83 e⁻, QE 77 % at 525 nm, "
        "gain 0.51",
        "Point Grey white paper 'Sony Pregius Global Shutter CMOS Imaging Performance' (IMX174 by EMVA 1288)",
    ),
    assumptions=(
        "K = 1/(16 × 0.51) = 0.1225 DN/e⁻: our reading of the quoted 0.51 e⁻/DN as 16-bit DN over a 12-bit ADC",
        "the quoted EMVA saturation capacity is used as the well (EMVA's figure lies a few σ below the clip)",
        "the quoted temporal dark noise is used as read noise",
        "QE constant 0.77 over 400–700 nm (only the 525 nm value is quoted)",
        "offset 16 DN; dark current 10 e⁻/s at 25 °C doubling every 8 K (the EMVA simulator default); "
        "PRNU 0.5 %, DSNU 1.5 e⁻",
    ),
    parameters=dict(
        rows=1200,
        columns=1920,
        pitch_m=5.86e-6,
        fill_factor=1.0,
        quantum_efficiency=0.77,
        wavelength_range_nm=(400.0, 700.0),
        cfa="mono",
        full_well_e=32691.0,
        read_noise_e=6.83,
        dark_current_e_per_s=10.0,
        dark_reference_temperature_c=25.0,
        temperature_c=25.0,
        dark_doubling_k=8.0,
        conversion_gain_dn_per_e=1.0 / (16 * 0.51),
        offset_dn=16.0,
        bit_depth=12,
        prnu_percent=0.5,
        dsnu_e=1.5,
        blooming=False,
    ),
)

PRESETS: dict[str, Preset] = {p.name: p for p in (KAF3200ME, IMX363, IMX174)}
PRESET_NAMES: tuple[str, ...] = tuple(PRESETS)
if set(PRESET_NAMES) != set(get_args(PresetName)) or len(PRESET_NAMES) != len(get_args(PresetName)):
    raise RuntimeError("PresetName must list every preset exactly once")
