"""HTTP contract of /v1/sampling/patterns, /v1/filters and /v1/analysis/aliasing (real app, TestClient)."""

import math

import numpy as np
import pytest

from service.engine.limits import Limits


def test_jittered_pattern_and_spectrum(client, assert_ok):
    data = assert_ok(
        client.post("/v1/sampling/patterns", json={"sampler": "jittered", "grid": [16, 8], "seed": 5})
    ).json()
    pts = np.array(data["points"])
    assert pts.shape == (128, 2) and data["count"] == 128 and data["grid"] == [16, 8]
    cells = np.floor(pts[:, 0] * 16) + 16 * np.floor(pts[:, 1] * 8)
    assert sorted(cells) == list(range(128))  # one point per stratum
    spec = data["spectrum"]
    assert spec["radial_mean"][0] == pytest.approx(128.0)
    assert spec["frequencies_nyquist"][1] == pytest.approx(1 / (0.5 * math.sqrt(128)))
    again = client.post("/v1/sampling/patterns", json={"sampler": "jittered", "grid": [16, 8], "seed": 5}).json()
    assert again["points"] == data["points"]


def test_poisson_pattern_png_and_json(client, assert_ok):
    data = assert_ok(
        client.post("/v1/sampling/patterns", json={"sampler": "poisson_disk", "count": 2000, "seed": 5})
    ).json()
    assert data["count"] == pytest.approx(2000, rel=0.05) and data["radius"] > 0 and data["method"] == "cells"
    r = assert_ok(
        client.post("/v1/sampling/patterns?format=png", json={"sampler": "poisson_disk", "count": 500}), "image/png"
    )
    assert r.content[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "body,field",
    [
        ({"sampler": "halton2", "count": 10}, "sampler"),
        ({"sampler": "random"}, "body"),
        ({"sampler": "random", "count": 0}, "count"),
        ({"sampler": "random", "count": 10, "radius": 0.1}, "body"),
        ({"sampler": "random", "radius": 0.1}, "radius"),
        ({"sampler": "poisson_disk", "radius": 0.5}, "radius"),
        ({"sampler": "poisson_disk", "count": 100, "method": "voronoi"}, "method"),
        ({"sampler": "random", "count": 10, "colour": 1}, "colour"),
    ],
)
def test_pattern_bad_input(client, assert_problem, body, field):
    assert_problem(client.post("/v1/sampling/patterns", json=body), 422, field)


def test_pattern_limits(make_client, assert_problem):
    small = make_client(Limits(max_pattern_points=1000, max_spectrum_terms=10**6))
    assert_problem(small.post("/v1/sampling/patterns", json={"sampler": "random", "count": 1001}), 413, "count")
    assert_problem(small.post("/v1/sampling/patterns", json={"sampler": "random", "grid": [40, 40]}), 413, "grid")
    assert_problem(
        small.post("/v1/sampling/patterns", json={"sampler": "random", "count": 100, "f_max": 100}), 413, "f_max"
    )


def test_filter_list_and_one_filter(client, assert_ok):
    data = assert_ok(client.get("/v1/filters")).json()
    byname = {f["name"]: f for f in data["filters"]}
    assert byname["mitchell"]["parameters"] == {"B": pytest.approx(1 / 3), "C": pytest.approx(1 / 3)}
    assert byname["sinc"]["warnings"] and data["parameter_ranges"]["B"] == [-1.0, 2.0]
    one = assert_ok(client.get("/v1/filters/mitchell?B=0&C=0.5&points=5")).json()
    # Catmull-Rom interpolates: h(0) = 1, h(±1) = 0, and integrates to 1
    assert one["values"] == pytest.approx([0.0, 0.0, 1.0, 0.0, 0.0], abs=1e-12)
    assert one["integral"] == pytest.approx(1.0, abs=1e-12)
    tent = assert_ok(client.get("/v1/filters/tent?radius=1&frequencies=3&f_max=1")).json()
    assert tent["response"] == pytest.approx([1.0, 4 / math.pi**2, 0.0], abs=1e-12)  # sinc²(f)
    assert assert_ok(client.get("/v1/filters/sinc")).json()["warnings"]
    png = assert_ok(client.get("/v1/filters/kaiser_sinc?half_width=15&format=png"), "image/png")
    assert png.content[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "url,field",
    [
        ("/v1/filters/nope", "name"),
        ("/v1/filters/mitchell?B=2.5", "B"),
        ("/v1/filters/mitchell?C=-1.5", "C"),
        ("/v1/filters/kaiser_sinc?beta=-1", "beta"),
        ("/v1/filters/box?radius=abc", "radius"),
        ("/v1/filters/box?sigma=1", "sigma"),
        ("/v1/filters/box?points=2", "points"),
        ("/v1/filters/box?format=exr", "format"),
        ("/v1/filters/catmull_rom?B=0", "B"),
    ],
)
def test_filter_bad_input(client, assert_problem, url, field):
    assert_problem(client.get(url), 422, field)


def test_aliasing_numbers_images_and_png(client, assert_ok):
    body = {
        "zone_plate": {"relative_frequency": 2.0},
        "sample_grid": [32, 32],
        "output_grid": [128, 128],
        "filter": {"name": "mitchell", "params": {"B": 0.3333, "C": 0.3333}},
    }
    data = assert_ok(client.post("/v1/analysis/aliasing", json=body)).json()
    e = data["energies"]
    assert e["prealiasing"] + e["postaliasing"] + e["blur"] + e["cross"] == pytest.approx(e["total_error"], rel=1e-9)
    assert np.array(data["images"]["reconstruction"]).shape == (128, 128)
    assert np.array(data["images"]["samples"]).shape == (32, 32)
    box = client.post("/v1/analysis/aliasing", json={**body, "filter": {"name": "box"}, "images": False}).json()
    assert box["images"] is None and box["energies"]["postaliasing"] > e["postaliasing"]
    # k in rad/m² with the pitch: the same zone plate as relative_frequency 2 on 32 samples
    k = math.pi * 2.0 / 32 / (5e-6) ** 2
    same = client.post(
        "/v1/analysis/aliasing", json={**body, "zone_plate": {"k": k, "pitch_m": 5e-6}, "images": False}
    ).json()
    assert same["energies"]["total_error"] == pytest.approx(e["total_error"], rel=1e-9)
    png = assert_ok(client.post("/v1/analysis/aliasing?format=png", json=body), "image/png")
    assert png.content[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "body,field,status",
    [
        ({"filter": {"name": "nope"}}, "filter.name", 422),
        ({"filter": {"name": "mitchell", "params": {"B": 3}}}, "filter.params.B", 422),
        ({"filter": {"name": "kaiser_sinc", "params": {"beta": -2}}}, "filter.params.beta", 422),
        ({"output_grid": [500, 500]}, "output_grid", 422),
        ({"zone_plate": {"k": 1e9, "relative_frequency": 1}}, "zone_plate", 422),
        ({"output_grid": [4096, 4096], "images": False}, "output_grid", 413),
        ({"output_grid": [2048, 2048]}, "output_grid", 413),
    ],
)
def test_aliasing_bad_input(client, assert_problem, body, field, status):
    assert_problem(client.post("/v1/analysis/aliasing", json=body), status, field)


def test_openapi_lists_the_new_paths(client):
    paths = client.get("/openapi.json").json()["paths"]
    for p in ("/v1/sampling/patterns", "/v1/filters", "/v1/filters/{name}", "/v1/analysis/aliasing"):
        assert p in paths
