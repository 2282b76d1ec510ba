"""The built-in 3-D scenes: Mitsuba's Cornell box and two scenes with closed-form radiance.

Each is a canonical scene dictionary (Mitsuba 3's ``load_dict`` form, checked like any description),
with the camera pose it is framed for and that framing's field of view.  Lengths in metres, spectral
radiance in W·sr⁻¹·m⁻²·nm⁻¹; RGB values are upsampled to spectra by Mitsuba (Jakob, W. & Hanika, J.
(2019), "A Low-Dimensional Function Space for Efficient Spectral Upsampling", Computer Graphics Forum
38(2), 147–155, https://doi.org/10.1111/cgf.13626), emitter RGB additionally multiplied by the D65
illuminant.

- ``cornell_box``: Mitsuba's own (``mitsuba.cornell_box()``; Mitsuba 3: Jakob, W. et al. (2022),
  *Mitsuba 3 renderer*, https://mitsuba-renderer.org), without its sensor;
- ``textured_plane``: an emitting checkerboard chart (the analytic checkerboard scene in 3-D);
- ``sphere_envmap``: a diffuse sphere under a uniform sky, radiance exactly ρ·L.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["BUILTINS", "Builtin", "builtin_entry"]

#: RGB reflectances of the Cornell box's walls (Mitsuba's values)
WHITE, GREEN, RED = [0.885809, 0.698859, 0.666422], [0.105421, 0.37798, 0.076425], [0.570068, 0.0430135, 0.0443706]


def _tf(*ops):
    return {"type": "transform", "ops": list(ops)}


def _cornell_box() -> dict:
    """Mitsuba's own Cornell box (mitsuba.cornell_box(), 2 m across), without its sensor."""
    ref = lambda i: {"type": "ref", "id": i}  # noqa: E731
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "white": {"type": "diffuse", "reflectance": {"type": "rgb", "value": WHITE}},
        "green": {"type": "diffuse", "reflectance": {"type": "rgb", "value": GREEN}},
        "red": {"type": "diffuse", "reflectance": {"type": "rgb", "value": RED}},
        "light": {
            "type": "rectangle",
            "to_world": _tf(
                {"scale": [0.23, 0.19, 0.19]},
                {"rotate": {"axis": [1, 0, 0], "angle": 90}},
                {"translate": [0.0, 0.99, 0.01]},
            ),
            "bsdf": ref("white"),
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [18.387, 13.9873, 6.75357]}},
        },
        "floor": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"translate": [0.0, -1.0, 0.0]}),
            "bsdf": ref("white"),
        },
        "ceiling": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0.0, 1.0, 0.0]}),
            "bsdf": ref("white"),
        },
        "back": {"type": "rectangle", "to_world": _tf({"translate": [0.0, 0.0, -1.0]}), "bsdf": ref("white")},
        "green-wall": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [0, 1, 0], "angle": -90}}, {"translate": [1.0, 0.0, 0.0]}),
            "bsdf": ref("green"),
        },
        "red-wall": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [0, 1, 0], "angle": 90}}, {"translate": [-1.0, 0.0, 0.0]}),
            "bsdf": ref("red"),
        },
        "small-box": {
            "type": "cube",
            "to_world": _tf(
                {"scale": 0.3}, {"rotate": {"axis": [0, 1, 0], "angle": -17}}, {"translate": [0.335, -0.7, 0.38]}
            ),
            "bsdf": ref("white"),
        },
        "large-box": {
            "type": "cube",
            "to_world": _tf(
                {"scale": [0.3, 0.61, 0.3]},
                {"rotate": {"axis": [0, 1, 0], "angle": 18.25}},
                {"translate": [-0.33, -0.4, -0.28]},
            ),
            "bsdf": ref("white"),
        },
    }


def _textured_plane() -> dict:
    """An emitting 1 m × 1 m plane z = 0 (facing +z) carrying a checkerboard chart of 8 × 8 squares of
    0.125 m: spectral radiance 0.9 and 0.1 W·sr⁻¹·m⁻²·nm⁻¹ (flat spectra); the square whose lower-left
    corner is (−0.5, −0.5) m is bright.  Nothing else: rays that miss it see 0."""
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "chart": {
            "type": "rectangle",
            "to_world": _tf({"scale": [0.5, 0.5, 1.0]}),
            "emitter": {
                "type": "area",
                "radiance": {
                    "type": "checkerboard",
                    "color0": {"type": "uniform", "value": 0.9},
                    "color1": {"type": "uniform", "value": 0.1},
                    "to_uv": _tf({"scale": [4.0, 4.0, 1.0]}),
                },
            },
            "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 0.0}},
        },
    }


def _sphere_envmap() -> dict:
    """A diffuse sphere (radius 0.5 m at the origin, reflectance 0.5, flat) under a uniform environment of
    spectral radiance 1 W·sr⁻¹·m⁻²·nm⁻¹: a convex body sees only the sky, so its radiance is exactly
    0.5 and the background exactly 1 (a closed form for the renderer)."""
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "sky": {"type": "constant", "radiance": {"type": "uniform", "value": 1.0}},
        "ball": {
            "type": "sphere",
            "center": [0.0, 0.0, 0.0],
            "radius": 0.5,
            "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 0.5}},
        },
    }


@dataclass(frozen=True)
class Builtin:
    """A built-in scene: its name, a one-line description, a function making its canonical dictionary,
    its default camera pose (origin, target, up in metres) and the field of view it is framed for."""

    name: str
    description: str
    make: Callable[[], dict]
    camera: dict
    fov_deg: float  # the field of view the scene is framed for (full angle along the smaller sensor side), degrees


BUILTINS = {
    "cornell_box": Builtin(
        "cornell_box",
        "Mitsuba's Cornell box (mitsuba.cornell_box()): 2 m box, area light "
        "(RGB radiance 18.4, 14.0, 6.75 upsampled × D65), path tracer max_depth 8",
        _cornell_box,
        {"origin": [0.0, 0.0, 3.9], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]},
        39.3077,
    ),
    "textured_plane": Builtin(
        "textured_plane",
        (_textured_plane.__doc__ or "").split("\n")[0] + " 8 × 8 checkerboard "
        "chart (0.9 / 0.1 W·sr⁻¹·m⁻²·nm⁻¹), the analytic checkerboard scene in 3-D",
        _textured_plane,
        {"origin": [0.0, 0.0, 1.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]},
        53.13,
    ),
    "sphere_envmap": Builtin(
        "sphere_envmap",
        "diffuse sphere (r = 0.5 m, reflectance 0.5) under a uniform "
        "environment of 1 W·sr⁻¹·m⁻²·nm⁻¹: sphere radiance exactly 0.5, background 1",
        _sphere_envmap,
        {"origin": [0.0, 0.0, 3.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]},
        30.0,
    ),
}


def builtin_entry(name: str) -> dict:
    """A built-in scene as listed by GET /v1/scenes: description, default camera, framing, the dictionary."""
    b = BUILTINS[name]
    return {
        "name": b.name,
        "description": b.description,
        "camera": b.camera,
        "framed_fov_deg": b.fov_deg,
        "units": {"length": "m", "spectral_radiance": "W·sr⁻¹·m⁻²·nm⁻¹"},
        "scene": {"kind": "mitsuba", "builtin": b.name},
        "scene_dict": b.make(),
    }
