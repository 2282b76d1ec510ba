"""Seeded captures and displays keep their bytes: SHA-256 of the JSON (timings removed), EXR and PNG
outputs, pinned before the code was reorganised into layers.  A change that alters these must say so.

Re-pinned once (issue 12): the sample streams are unchanged, but std_error is now pooled over neighbourhoods
(new values in JSON and EXR), the plan gained error_degrees_of_freedom and a new error_model text (JSON),
and the stable shifted-data accumulation rounds the means differently (≤ 3·10⁻¹⁴ relative).  PNGs unchanged.

Re-pinned for the retina only (issue 12 defect 4): the cone mosaic is now locally hexagonal (conformal annuli
instead of a radially warped lattice), so the cones' positions, and with them every retina output, changed.

Re-pinned ccd_edge_dn and display_crt (issue 12, no false zeros): std_error only (JSON and EXR) — photosites whose
samples varied bring at least their floor to the pooled variance, and a neighbourhood none of whose samples varied
but whose means differ gets the rule-of-three bound; means and PNGs unchanged.

Re-pinned ccd_zone_plate, ccd_edge_dn, retina and display_crt (similarity-weighted pooling): std_error and the plan's
error_model text and degrees of freedom only (JSON and EXR) — neighbours whose sample variance exceeds the
photosite's own upper bound count less; means and PNGs unchanged.

The JSON is pinned with every number rounded to float32 (the EXR's precision) before it is hashed, and the EXR by its
channels' exact float32 pixels with its header's numbers (its ``plan`` and ``request`` JSON, ``estimated_rmse``) rounded
the same way; the PNG bytes are pinned exactly.  Float64 values differ in their last bits between machines: on an AMD EPYC
without AVX-512 (numpy's dispatch X86_V3, OpenBLAS's Haswell kernels) the JSON and EXR bytes of display_crt and retina differed
from those pinned on an AVX-512 machine (the EXR in the float64 plan of its header), and the JSON was the same with numpy's
AVX2 paths disabled (``NPY_DISABLE_CPU_FEATURES=X86_V3``), so the last bits come from CPU-specific kernels below
numpy's ufuncs (BLAS, the compiled kernels' instruction selection).  A float64 change of a few ulps moves a float32
rounding with probability about 2⁻²⁹ per value; a change of the physics moves far more."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile

import numpy as np
import OpenEXR
import pytest

from service import capture, display
from service.app.codecs import encode
from service.engine.limits import Limits

REQUESTS = {
    "ccd_zone_plate": (
        capture,
        {
            "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
            "sensor": {"kind": "ccd", "rows": 24, "columns": 20, "pitch_m": 5e-6, "fill_factor": 1.0},
            "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
            "output_quantity": "filtered_radiance",
        },
    ),
    "ccd_edge_dn": (
        capture,
        {
            "scene": {"kind": "slanted_edge", "angle_deg": 5, "contrast": 0.5, "mean_radiance": 0.002},
            "sensor": {"preset": "imx363", "rows": 16, "columns": 16},
            "optics": {"kind": "thin_lens", "f_number": 4, "scene_distance_m": 2, "focus_distance_m": 2},
            "sampling": {"sampler": "sobol", "samples_per_pixel": 16, "seed": 3},
            "exposure_s": 0.01,
            "output_quantity": "dn",
        },
    ),
    "retina": (
        capture,
        {
            "scene": {"kind": "grating", "frequency_cycles_per_m": 3000},
            "sensor": {"kind": "retina", "field_deg": [0.3, 0.3], "center_ecc_deg": [3, 0]},
            "sampling": {"samples_per_pixel": 8, "seed": 2},
            "output_quantity": "isomerizations",
        },
    ),
    "display_crt": (
        display,
        {
            "image": {"values": [[0, 255, 0], [255, 64, 255], [0, 255, 0]]},
            "display": {"kind": "crt", "mask": "shadow_mask"},
            "oversampling": 4,
            "spectral_wavelengths_nm": [450, 550.5],
            "time_slices_s": [0.001],
        },
    ),
}

PINNED = {
    "ccd_zone_plate": {
        "json": "5eaec9b0d477863abb6c0d8b3268efb121be6072a3c29365cbdd412c2a2c4fb4",
        "exr": "bd85b307b3522efefcaa8dc5a48f1d7658d59f5e9421896878384158228e1132",
        "png": "0a0c90f9632cd9955def9a9608028d8850f282f16ab03db69d822dba1e8b5c2a",
    },
    "ccd_edge_dn": {
        "json": "d34a91ee6091b0b81989bacd98663a9f106af7a24a3eb647ad3d19f7bdfcb6c9",
        "exr": "7b7fd58876427c684dcc4f12222ca92ea9d6ddff04fb52d2b8112c0473b43a45",
        "png": "0c8edd72f1eca2ca66e7b8cf5c1f9ea5c84088fe6f05694404f3326183478cb0",
    },
    "retina": {
        "json": "8c74c08efc91fba55e9366d9bcad19e888835d931936f8dcf6b2e19f9b339b5c",
        "exr": "222adf8e1313da0814a12cae767848b8b0113835bd1514faf88f1c8a2e49f017",
        "png": "682b1f06498edafd184a4c524feb7ddef4bfac86fa9d445d1048afcaf0218187",
    },
    "display_crt": {
        "json": "906db7e7085258ff154fb6275ba41a1f44c19310798375e91c0a224dbe182634",
        "exr": "77ed7d69489231d9ada3d64fe7639b25aea07ffde6c774b4cdf1ead5f0f4f7a8",
        "png": "27b003cfc21b88e9e1811eb0557c083aacd53062a459560e821b13763ff19236",
    },
}


def _float32(value):
    """``value`` (parsed JSON) with every float rounded to float32 (see the module docstring)."""
    if isinstance(value, float):
        return float(np.float32(value))
    if isinstance(value, list):
        return [_float32(v) for v in value]
    if isinstance(value, dict):
        return {k: _float32(v) for k, v in value.items()}
    return value


def _exr_digest(data: bytes) -> str:
    """SHA-256 of an OpenEXR file's channels (name, type and exact pixel bytes) and header (numbers, and the
    numbers of JSON-valued strings, rounded to float32)."""
    fd, path = tempfile.mkstemp(suffix=".exr")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        with OpenEXR.File(path) as exr:
            header, channels = exr.header(), exr.channels()
            h = hashlib.sha256()
            for key in sorted(header):
                value = header[key]
                if isinstance(value, str):
                    try:
                        value = json.dumps(_float32(json.loads(value)), separators=(",", ":"))
                    except ValueError:
                        pass
                elif isinstance(value, float):
                    value = float(np.float32(value))
                h.update(f"{key}={value}\n".encode())
            for name in sorted(channels):
                pixels = np.ascontiguousarray(channels[name].pixels)
                h.update(f"{name}:{pixels.dtype.str}:{pixels.shape}\n".encode())
                h.update(pixels.tobytes())
            return h.hexdigest()
    finally:
        os.unlink(path)


@pytest.mark.parametrize("name", sorted(REQUESTS))
def test_seeded_outputs_keep_their_bytes(name):
    fn, request = REQUESTS[name]
    result = fn(request, Limits())
    body = json.loads(encode(result, "json"))
    body.pop("timing_s")
    body.pop("timings_s")
    got = {
        "json": hashlib.sha256(json.dumps(_float32(body), separators=(",", ":")).encode()).hexdigest(),
        "exr": _exr_digest(encode(result, "exr")),
        "png": hashlib.sha256(encode(result, "png")).hexdigest(),
    }
    assert got == PINNED[name]
