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
photosite's own upper bound count less; means and PNGs unchanged."""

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
        "json": "1b6593a5ba3e47cef19a2d444a93fd524f9409cf94cfadaac8b060f409e62ae4",
        "exr": "026eea0bb22142947a511c7b7fc16a8ca595433d20f18f155bd59ca2262b0e18",
        "png": "0a0c90f9632cd9955def9a9608028d8850f282f16ab03db69d822dba1e8b5c2a",
    },
    "ccd_edge_dn": {
        "json": "2201d420752c1cd6a04820723aa364471cc0c7767b836d9ba2fb590eea05c230",
        "exr": "ddfed7bbd4876bd8a9b9ea67b734431aa24a3f107437c86f2816405aa4c619d7",
        "png": "0c8edd72f1eca2ca66e7b8cf5c1f9ea5c84088fe6f05694404f3326183478cb0",
    },
    "retina": {
        "json": "291c9166bdd0d3d831e7db230ca3ec8d308af9e49b501f5be4d67aedae51824c",
        "exr": "35414139694d3d9f23c120351d4a5fd841710e975ec03ac397c7bce68759e602",
        "png": "682b1f06498edafd184a4c524feb7ddef4bfac86fa9d445d1048afcaf0218187",
    },
    "display_crt": {
        "json": "bd007d3e11c86421ccc30db50a0ffea785a86c6891e71ae59daa7faeda15451c",
        "exr": "f070b556695f9cdc7df6d1a2c6a456f8121b372468cd21eb2e588cdc074ef4b1",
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
