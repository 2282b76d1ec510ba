"""The configuration of the 3-D scene layer: asset store, renderer choice, batch and cache sizes.

:class:`Scene3DConfig` holds everything :mod:`service.scenes3d` would otherwise read from the
environment.  The layer reads no environment variable itself: the application builds the configuration
from its settings (``service.app.settings.Settings.scenes3d_config``, which reads ``SENSORIUM_*`` and
``DRJIT_LIBLLVM_PATH`` once) and hands it over with :func:`configure`; every module here asks
:func:`current`.  Until :func:`configure` is called, :func:`current` returns the defaults below (the same
as the settings' defaults).

The renderer's ``variant`` and ``llvm_path`` take effect when the variant is selected, once per process
(:func:`service.scenes3d.renderer.renderer`); the other fields are read on every use.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

__all__ = ["VARIANTS", "Scene3DConfig", "configure", "current", "default_asset_dir", "is_configured", "overridden"]

VARIANTS = ("auto", "llvm_ad_spectral", "scalar_spectral")


def default_asset_dir() -> str:
    """``<tmp>/sensorium-assets-<uid>``: the asset directory when none is configured."""
    return os.path.join(tempfile.gettempdir(), f"sensorium-assets-{os.getuid()}")


@dataclass(frozen=True)
class Scene3DConfig:
    """What the 3-D scene layer is configured with (sizes in bytes, counts dimensionless).

    Attributes
    ----------
    asset_dir : str
        Directory uploaded assets are kept in (created with mode 0700); empty: :func:`default_asset_dir`.
    max_asset_bytes : int
        Largest uploaded asset, bytes.
    max_asset_pixels : int
        Most pixels of an uploaded image (width × height).
    max_asset_elements : int
        Most vertices or faces of an uploaded mesh.
    max_assets_total_bytes : int
        Most bytes of all uploaded assets together.
    variant : {"auto", "llvm_ad_spectral", "scalar_spectral"}
        Mitsuba variant: auto selects LLVM where a libLLVM 19 loads (checked in a child process), else
        scalar; the other two force one.
    llvm_path : str or None
        The libLLVM that Dr.Jit loads in this process: the value of ``DRJIT_LIBLLVM_PATH`` in the process
        environment (Dr.Jit reads that variable itself; see :mod:`service.scenes3d.renderer`).  None:
        unset, Dr.Jit searches the usual places.
    batch_rays : int
        Rays per Mitsuba call of the numpy reference path (the kernel is compiled once per scene and batch
        shape); at least 1024.
    drjit_batch_rays : int
        Most lanes of one traced kernel of the Dr.Jit ray path (:mod:`service.scenes3d.drjit_rays`): whole
        photosites per batch, about 40 bytes per lane; at least 1024.
    drjit_freeze : bool
        Replay the Dr.Jit ray path's recorded kernels (:func:`drjit.freeze`) when a capture has the layout of
        an earlier one (same scene, lanes per batch, samples per photosite and replicate, sampler, optics
        kind), instead of tracing them again; the results are the same bits either way.
    scalar_max_rays : int
        Most rays one request may trace in the scalar_spectral fallback (about 17 µs each).
    cache_scenes : int
        Loaded scenes kept (least recently used dropped first); at least 1.
    """

    asset_dir: str = field(default_factory=default_asset_dir)
    max_asset_bytes: int = 16 * 1024 * 1024
    max_asset_pixels: int = 2048 * 2048
    max_asset_elements: int = 2_000_000
    max_assets_total_bytes: int = 1 << 30
    variant: str = "auto"
    llvm_path: str | None = None
    batch_rays: int = 1 << 18
    drjit_batch_rays: int = 1 << 20
    drjit_freeze: bool = True
    scalar_max_rays: int = 1 << 20
    cache_scenes: int = 4

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"Mitsuba variant {self.variant!r}: use {', '.join(VARIANTS)}")


_CONFIG: Scene3DConfig | None = None


def configure(config: Scene3DConfig | None) -> None:
    """Make ``config`` the layer's configuration (None: back to the defaults)."""
    global _CONFIG
    _CONFIG = config


def is_configured() -> bool:
    """Whether :func:`configure` has given the layer a configuration."""
    return _CONFIG is not None


def current() -> Scene3DConfig:
    """The configuration in force: the one given to :func:`configure`, else the defaults."""
    config = _CONFIG
    if config is None:
        config = Scene3DConfig()
    return config


@contextmanager
def overridden(**changes) -> Iterator[Scene3DConfig]:
    """Run a block with some fields changed (e.g. ``overridden(batch_rays=3000)``); restored after it."""
    previous = _CONFIG
    changed = replace(current(), **changes)
    configure(changed)
    try:
        yield changed
    finally:
        configure(previous)
