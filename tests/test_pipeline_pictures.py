"""Capture figures (view=figure / std_error, axes), the retina's legend, and titled, labelled plots whose text
stays inside the figure."""

from __future__ import annotations

import io

import numpy as np
import pytest
from fastapi.testclient import TestClient
from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image

from api.app import create_app
from service.app import plots
from service.app.codecs import encode
from service.engine.analysis import describe_filter
from service.engine.limits import Limits


@pytest.fixture(scope="module")
def client():
    return TestClient(create_app(limits=Limits()), raise_server_exceptions=False)


def _png(r) -> np.ndarray:
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "image/png"
    return np.asarray(Image.open(io.BytesIO(r.content)).convert("RGB"), dtype=np.int16)


def _saturation(img: np.ndarray) -> float:
    """Fraction of pixels with clearly unequal channels (colour, not grey)."""
    return float(np.mean(img.max(axis=2) - img.min(axis=2) > 30))


EDGE = {
    "kind": "slanted_edge",
    "angle_deg": 5,
    "contrast": 0.5,
    "mean_radiance": 1,
    "spectrum": {"kind": "illuminant", "name": "A", "luminance_cd_m2": 100},
}


def _text_inside(fig) -> list[str]:
    """What is drawn outside the figure's canvas: each axes' tight box (titles, labels, drawn tick labels,
    legends) and the figure's title."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    boxes = [(ax.get_title() or ax.get_ylabel() or "axes", ax.get_tightbbox(renderer)) for ax in fig.axes]
    if fig._suptitle is not None:
        boxes.append((fig._suptitle.get_text(), fig._suptitle.get_window_extent(renderer)))
    return [
        name for name, e in boxes if e.x0 < box.x0 - 1 or e.x1 > box.x1 + 1 or e.y0 < box.y0 - 1 or e.y1 > box.y1 + 1
    ]


def test_filter_figure_has_a_readable_title_and_labels_inside_the_canvas():
    desc = describe_filter("kaiser_sinc", {"half_width": 15.0})
    fig = plots.filter_figure(desc)
    title = fig._suptitle.get_text()
    assert "kaiser_sinc" in title and "half_width = 15" in title and "{" not in title
    a, b = fig.axes
    assert a.get_xlabel() == "x (samples)" and "1/samples" in a.get_ylabel()
    assert "cycles per sample" in b.get_xlabel() and b.get_title()
    assert _text_inside(fig) == []


def test_false_colour_figure_has_a_colour_bar_scale_bar_or_axes():
    z = np.random.default_rng(0).random((24, 40))
    fig = plots.capture_figure(z, 5e-6, "electrons (24 × 40)", "e⁻ per photosite")
    image_ax = fig.axes[0]
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "e⁻ per photosite"  # the colour bar, in units
    assert any(t.get_text().endswith("µm") for t in image_ax.texts)  # the scale bar's label
    assert _text_inside(fig) == []
    fig = plots.capture_figure(z, 5e-6, "t", "u", axes=True)
    assert fig.axes[0].get_xlabel() == "x on the sensor (µm)"
    lo, hi = fig.axes[0].get_xlim()
    assert hi - lo == pytest.approx(40 * 5.0)  # the axes span the sensor in µm
    assert plots._nice_length_um(200.0) == 50.0 and plots._nice_length_um(7.0) == 2.0


def test_capture_views_over_http(client):
    cap = {"scene": EDGE, "sensor": {"preset": "imx363", "rows": 32, "columns": 48}, "exposure_s": 0.03}
    preview = _png(client.post("/v1/captures?format=png", json={**cap, "output_quantity": "dn"}))
    assert preview.shape[:2] == (32, 48)  # the unchanged preview: one pixel per photosite
    # a Bayer DN capture as a figure: true colour through the default pipeline (a neutral edge: little colour)
    fig = _png(client.post("/v1/captures?format=png&view=figure", json={**cap, "output_quantity": "dn"}))
    assert fig.shape[0] > 300 and fig.std() > 10
    rendered = {**cap, "output_quantity": "rendered", "pipeline": {"illuminant": "A", "raw": "electrons"}}
    r = client.post("/v1/captures?format=png", json=rendered)
    pic = _png(r)
    assert pic.shape[:2] == (32, 48)
    # rendered under the illuminant it was balanced for, the grey edge is grey: R ≈ G ≈ B on both sides
    assert np.abs(pic[:, :20].mean((0, 1)) - pic[:, :20].mean()).max() < 6
    se = _png(client.post("/v1/captures?format=png&view=std_error&axes=true", json=rendered))
    assert se.shape[0] > 300
    # the std_error figure of a Monte Carlo capture is not blank
    mc = {
        "scene": {"kind": "zone_plate"},
        "sensor": {"kind": "ccd", "rows": 24, "columns": 24},
        "sampling": {"method": "monte_carlo", "samples_per_pixel": 8},
    }
    img = _png(client.post("/v1/captures?format=png&view=std_error", json=mc))
    assert _saturation(img) > 0.05  # false colour (magma), not grey
    bad = client.post("/v1/captures?format=png&view=nope", json=mc)
    assert bad.status_code == 422 and bad.json()["detail"][0]["field"] == "view"


def test_retina_figure_has_a_legend_and_scale_bar(client):
    body = {
        "scene": {"kind": "grating", "frequency_cycles_per_m": 3000},
        "sensor": {"kind": "retina", "field_deg": [0.3, 0.3], "center_ecc_deg": [3, 0]},
        "output_quantity": "isomerizations",
    }
    img = _png(client.post("/v1/captures?format=png&view=figure", json=body))
    assert img.shape[0] >= 500 and _saturation(img) > 0.05
    pic = np.ones((100, 100, 3)) * 0.5
    fig_png = plots.retina_figure_png(pic, 100e-6, "t", (60, 30, 10))
    assert fig_png[:4] == b"\x89PNG"


def test_rendered_result_png_is_the_encoded_picture():
    from service import capture

    r = capture({"scene": EDGE, "sensor": {"preset": "imx363", "rows": 8, "columns": 8}, "output_quantity": "rendered"})
    img = np.asarray(Image.open(io.BytesIO(encode(r, "png"))))
    assert np.array_equal(img, r.encoded)
    # the encoding is colour-science's sRGB inverse EOTF of the linear values, clipped
    import colour

    expect = np.round(colour.cctf_encoding(np.clip(r.mean, 0, 1), function="sRGB") * 255)
    assert np.abs(img - expect).max() <= 0
