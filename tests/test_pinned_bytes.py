"""Seeded captures and displays keep their bytes: SHA-256 of the JSON (timings removed), EXR and PNG
outputs, pinned before the code was reorganised into layers.  A change that alters these must say so.

Re-pinned once (issue 12): the sample streams are unchanged, but std_error is now pooled over neighbourhoods
(new values in JSON and EXR), the plan gained error_degrees_of_freedom and a new error_model text (JSON),
and the stable shifted-data accumulation rounds the means differently (≤ 3·10⁻¹⁴ relative).  PNGs unchanged.

Re-pinned for the retina only (issue 12 defect 4): the cone mosaic is now locally hexagonal (conformal annuli
instead of a radially warped lattice), so the cones' positions, and with them every retina output, changed.

Re-pinned ccd_edge_dn and display_crt (issue 12, no false zeros): std_error only (JSON and EXR) — photosites whose
samples varied bring at least their floor to the pooled variance, and a neighbourhood none of whose samples varied
but whose means differ gets the rule-of-three bound; means and PNGs unchanged."""

from __future__ import annotations

import hashlib
import json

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
        "json": "f56d4776c7fbe857fbba50800172d96c18384050aebd2dbc986c5463d489750e",
        "exr": "2d1d61dcc15ce9451d6bd333fe4b8857672f4cc6f8bf35fa752d3d6b3d846e84",
        "png": "0a0c90f9632cd9955def9a9608028d8850f282f16ab03db69d822dba1e8b5c2a",
    },
    "ccd_edge_dn": {
        "json": "9512cf12eeb7b316cb96a4cc5703172ce261e78406208fd1c3ff08ec1365b62d",
        "exr": "a170e1b60e82f4846abc601ae16ae819f94c7ab87b43228b339d146f5c7ecf8b",
        "png": "0c8edd72f1eca2ca66e7b8cf5c1f9ea5c84088fe6f05694404f3326183478cb0",
    },
    "retina": {
        "json": "2fdf62609cf8cf5197433e60e15c44f269390a508a92d7a16d28beb92d504e2e",
        "exr": "8313189e5079919496838b464be7e53c4bc5a1dde5b8d94680c1f43de889fd26",
        "png": "682b1f06498edafd184a4c524feb7ddef4bfac86fa9d445d1048afcaf0218187",
    },
    "display_crt": {
        "json": "09d7084c9623ceb2f12e07d274a3331dbf79564ac8b30866a0e5ad5f29c5a6c9",
        "exr": "c266ac6f6f6df6dc89f9c035bd28d9938705948431f10be3a8212a09b8d5726d",
        "png": "27b003cfc21b88e9e1811eb0557c083aacd53062a459560e821b13763ff19236",
    },
}


@pytest.mark.parametrize("name", sorted(REQUESTS))
def test_seeded_outputs_keep_their_bytes(name):
    fn, request = REQUESTS[name]
    result = fn(request, Limits())
    body = json.loads(encode(result, "json"))
    body.pop("timing_s")
    body.pop("timings_s")
    got = {
        "json": hashlib.sha256(json.dumps(body, separators=(",", ":")).encode()).hexdigest(),
        "exr": hashlib.sha256(encode(result, "exr")).hexdigest(),
        "png": hashlib.sha256(encode(result, "png")).hexdigest(),
    }
    assert got == PINNED[name]
