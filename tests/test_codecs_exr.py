"""The strip-parallel OpenEXR writer: the very file the OpenEXR library writes in one call, read back by it."""

from __future__ import annotations

import io

import numpy as np
import OpenEXR
import pytest

from service.app import codecs


def _channels(rows: int, cols: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(rows * 7 + cols)
    se = np.abs(rng.normal(0.02, 0.002, (rows, cols)))
    se[::5] = np.nan  # a channel with NaN rows (no error estimate)
    return {"mean": rng.random((rows, cols)).astype(np.float32), "std_error": se}


@pytest.mark.parametrize("compression", sorted(codecs._LINES_PER_BLOCK))
@pytest.mark.parametrize(("rows", "cols"), [(1100, 1000), (2001, 600)])
def test_strips_make_the_librarys_own_file(compression, rows, cols):
    """Rows not a multiple of the strip or of the block height; every compression: the same bytes as one
    call of the library, and the library reads the channels back unchanged."""
    ch = _channels(rows, cols)
    assert rows * cols >= codecs._STRIP_MIN_PIXELS  # written in strips
    head = {"units": "W·sr⁻¹·m⁻²·nm⁻¹", "request": '{"a": 1}'}
    whole = codecs._exr_file({k: np.asarray(v, dtype=np.float32) for k, v in ch.items()}, head, compression)
    got = codecs.exr_bytes(ch, head, compression)
    assert got == whole
    back = OpenEXR.File(io.BytesIO(got), separate_channels=True).channels()
    for k, v in ch.items():
        assert np.array_equal(back[k].pixels, v.astype(np.float32), equal_nan=True)


def test_strips_written_behind_other_bytes_of_a_stream():
    """write_exr writes at the stream's position and returns the file's size (offsets are file-relative)."""
    ch = _channels(1024, 1024)
    buf = io.BytesIO()
    buf.write(b"prefix")
    size = codecs.write_exr(buf, ch, {}, "zip")
    assert buf.getvalue()[6:] == codecs.exr_bytes(ch, {}, "zip") and size == len(buf.getvalue()) - 6


def test_the_compression_is_chosen_per_request(client, capture_body):
    """?exr_compression= writes the file in that compression (the library's own bytes); an unknown one is a
    422 naming the parameter."""
    from service import capture
    from service.engine.limits import Limits

    body = capture_body()
    ref = capture(body, Limits())
    for comp in ("zstd", "none"):
        r = client.post(f"/v1/captures?format=exr&exr_compression={comp}", json=body)
        assert r.status_code == 200 and r.content == ref.to_exr(comp)
    assert r.content != ref.to_exr("zip")
    r = client.post("/v1/captures?format=exr&exr_compression=lzw", json=body)
    assert r.status_code == 422 and "exr_compression" in r.text
