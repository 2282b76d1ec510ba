"""Seeded captures and displays keep their bytes: SHA-256 of the JSON (timings removed), EXR and PNG
outputs, pinned before the code was reorganised into layers.  A change that alters these must say so."""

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
        "json": "e0c8451ced9732c060c610981a03dfbab74a6e512496b5901f7917e8eecfb065",
        "exr": "85b2b715725735d8ab6b9cc1ed90e0179c34f8732041fa9eb40d97f10b89fe07",
        "png": "0a0c90f9632cd9955def9a9608028d8850f282f16ab03db69d822dba1e8b5c2a",
    },
    "ccd_edge_dn": {
        "json": "534555f6a51ef39b3eb1911e0906e189e011da327c84144b341a643a69dd49cf",
        "exr": "b361f14b6f7bdef9d3cfb46d203430e3838ceeaefa6ec88a46a2bf6f78a0b253",
        "png": "0c8edd72f1eca2ca66e7b8cf5c1f9ea5c84088fe6f05694404f3326183478cb0",
    },
    "retina": {
        "json": "1d13aef0b065956a5b610b8892ea6962e85bba7d838f269cbd6fb485ab9a7e09",
        "exr": "c572473e37c9ee05c59f80dc19a24568d258220da15c3707e9d6dcb5ed7bddc0",
        "png": "448a72193c71a86cd03b22039cd8e9168f250978954ba86d3cb07114601d7167",
    },
    "display_crt": {
        "json": "36e0747e77e550326216a2d404e6dc3f0dde730a72f6f1d2e4b30fef158c1c20",
        "exr": "54eb4bad50075643dbb013506fab3313ec948b1f0534c572ea70072c663e42a8",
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
