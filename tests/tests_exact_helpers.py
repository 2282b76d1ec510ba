"""Helpers for tests that need an exact reference for a capture (not imported by the engine)."""

import numpy as np
from exact import fresnel_box_mean_sin, pixel_boxes


def rmse_against(result):
    """RMSE of a zone-plate capture (static or separable flicker) against its exact box integral."""
    req = result.request
    sc = req["scene"]
    rows, cols, pitch = req["sensor"]["rows"], req["sensor"]["columns"], req["sensor"]["pitch_m"]
    x0, x1, y0, y1 = pixel_boxes(rows, cols, pitch)
    ref = sc["offset"] + sc["amplitude"] * fresnel_box_mean_sin(sc["k"], x0, x1, y0, y1).reshape(rows, cols)
    if sc.get("flicker"):
        import math

        f, m, ph = sc["flicker"]["frequency_hz"], sc["flicker"]["modulation"], sc["flicker"]["phase_rad"]
        w, T = 2 * math.pi * f, req["exposure_s"]
        ref = ref * (1 + m * (math.cos(ph) - math.cos(w * T + ph)) / (w * T))
    return float(np.sqrt(np.mean((result.mean - ref) ** 2)))
