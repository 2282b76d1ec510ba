"""The encoders: orjson JSON against the standard library's, OpenEXR written in memory (lossless, every
compression), float32 arrays written at float32's shortest repr."""

from __future__ import annotations

import io
import json

import numpy as np
import OpenEXR
import pytest

from service.app import codecs


def _stdlib(body: dict, ascii_only: bool) -> bytes:
    return json.dumps(body, ensure_ascii=ascii_only, allow_nan=False, separators=(",", ":")).encode()


@pytest.mark.parametrize("ascii_only", [True, False])
def test_json_reads_back_as_the_standard_librarys(ascii_only):
    rng = np.random.default_rng(3)
    a = rng.normal(size=(7, 5)) * 10.0 ** rng.integers(-300, 300, size=(7, 5))
    a[0, 0], a[1, 1], a[2, 2], a[3, 3] = np.nan, np.inf, -np.inf, -0.0
    a[4, 4] = 5e-324
    body = {
        "units": "W·sr⁻¹·m⁻²·nm⁻¹ 😀",
        "mean": codecs.rows(a),
        "ints": codecs.rows(np.arange(3)),
        "scalar": codecs.rows(np.float64(np.nan)),
        "nested": {"x": [1, 2.5, "ü"], "big": 2**70},
    }
    ref = {**body, "mean": json.loads(json.dumps(np.where(np.isfinite(a), a, 0.0).tolist()))}
    ref["mean"] = [[v if np.isfinite(a[i, j]) else None for j, v in enumerate(r)] for i, r in enumerate(ref["mean"])]
    ref["ints"] = [0.0, 1.0, 2.0]
    got = codecs.json_bytes(body, ascii_only=ascii_only)
    want = _stdlib(ref, ascii_only)
    assert json.loads(got) == json.loads(want)
    # the same doubles, bit for bit (json.loads compares -0.0 == 0.0, so check the signs too)
    back = np.array([[np.nan if v is None else v for v in r] for r in json.loads(got)["mean"]])
    fin = np.isfinite(a)
    assert np.array_equal(back[fin].view(np.uint64), a[fin].view(np.uint64))
    assert got.isascii() == ascii_only
    if ascii_only:  # the strings escaped exactly as json.dumps escapes them
        assert b'"W\\u00b7sr\\u207b\\u00b9\\u00b7m\\u207b\\u00b2\\u00b7nm\\u207b\\u00b9 \\ud83d\\ude00"' in got


def test_json_float32_is_written_at_float32_precision():
    a = np.array([0.1, 1 / 3, 3.4028235e38, 1e-45], dtype=np.float32)
    got = json.loads(codecs.json_bytes({"a": codecs.rows(a)}))["a"]
    assert [np.float32(v) for v in got] == list(a)  # round-trips to the same float32
    assert got[0] == 0.1  # shortest float32 repr, not 0.10000000149011612


@pytest.mark.parametrize("compression", ["zip", "zips", "piz", "zstd", "rle", "none"])
def test_exr_in_memory_is_lossless(compression):
    rng = np.random.default_rng(0)
    mean = rng.normal(size=(37, 53)).astype(np.float32)
    se = np.abs(rng.normal(size=(37, 53))).astype(np.float32)
    se[0, 0] = np.nan
    data = codecs.exr_bytes({"mean": mean, "std_error": se}, {"units": "W"}, compression=compression)
    f = OpenEXR.File(io.BytesIO(data), separate_channels=True)
    ch = f.channels()
    assert np.array_equal(ch["mean"].pixels, mean)
    assert np.array_equal(ch["std_error"].pixels, se, equal_nan=True)
    assert f.header()["units"] == "W"
