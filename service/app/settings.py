"""The service's settings: every limit, path and concurrency figure, read once at start-up.

:class:`Settings` is a pydantic-settings model: each field is read from the environment variable
``SENSORIUM_<FIELD>`` (upper case) when set, else takes the default below; ``DRJIT_LIBLLVM_PATH`` is
the one variable named by Dr.Jit itself.  :func:`get_settings` reads them once per process; the
table in ``docs/settings.md`` lists them all.
"""

from __future__ import annotations

import os
import tempfile
from functools import lru_cache
from importlib.metadata import PackageNotFoundError, version

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from service.engine.limits import Limits
from service.scenes3d.config import Scene3DConfig, configure, is_configured

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "VERSION", "Settings", "get_settings", "health_report"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000


def _version() -> str:
    try:
        return version("sensorium")
    except PackageNotFoundError:  # running from a source tree that was not installed
        return "0+unknown"


VERSION = _version()


class Settings(BaseSettings, Limits):
    """Limits (see :class:`service.engine.limits.Limits`) plus the service's paths and concurrency."""

    model_config = SettingsConfigDict(env_prefix="SENSORIUM_", frozen=True, extra="ignore")

    host: str = Field(DEFAULT_HOST, description="Address the HTTP service listens on.")
    port: int = Field(DEFAULT_PORT, ge=1, le=65535, description="TCP port the HTTP service listens on.")
    max_concurrent: int = Field(2, ge=1, description="Simulations that run at once in one service process.")
    max_body_bytes: int = Field(64 * 1024 * 1024, ge=1, description="Largest HTTP request body, bytes.")
    asset_dir: str = Field(
        default_factory=lambda: os.path.join(tempfile.gettempdir(), f"sensorium-assets-{os.getuid()}"),
        description="Directory uploaded assets are stored in (created with mode 0700).",
    )
    max_asset_bytes: int = Field(16 * 1024 * 1024, ge=1, description="Largest uploaded asset, bytes.")
    max_asset_pixels: int = Field(2048 * 2048, ge=1, description="Most pixels (width × height) of an uploaded image.")
    max_asset_elements: int = Field(2_000_000, ge=1, description="Most vertices or faces of an uploaded mesh.")
    max_assets_total_bytes: int = Field(1 << 30, ge=1, description="Most bytes of all uploaded assets together.")
    expose_versions: bool = Field(
        False, description="GET /v1/health reports the service's and Mitsuba's versions (off: no versions anywhere)."
    )
    mitsuba_variant: str = Field(
        "auto",
        pattern="^(auto|llvm_ad_spectral|scalar_spectral)$",
        description="Mitsuba variant for 3-D scenes: auto (LLVM where a libLLVM 19 "
        "loads, else scalar), llvm_ad_spectral or scalar_spectral.",
    )
    mitsuba_batch: int = Field(1 << 18, ge=1024, description="Rays per Mitsuba call (fixed batch shape).")
    mitsuba_drjit_batch: int = Field(
        1 << 20, ge=1024, description="Most rays per traced kernel of the Dr.Jit ray path (whole photosites)."
    )
    mitsuba_drjit_freeze: bool = Field(
        True, description="Replay the Dr.Jit ray path's recorded kernels (drjit.freeze) for a repeated layout."
    )
    mitsuba_scalar_max_rays: int = Field(
        1 << 20, ge=1, description="Most rays one request may trace with the scalar_spectral fallback."
    )
    mitsuba_cache: int = Field(4, ge=1, description="Loaded 3-D scenes kept in memory (least recently used dropped).")
    # ---- jobs, records and results (docs/jobs.md)
    data_dir: str = Field(
        default_factory=lambda: os.path.join(tempfile.gettempdir(), f"sensorium-data-{os.getuid()}"),
        description="Directory of the job database and the stored results (created with mode 0700).",
    )
    jobs_db: str | None = Field(None, description="Path of the SQLite job database; default DATA_DIR/jobs.sqlite3.")
    dask_scheduler: str | None = Field(
        None, description="Address of an existing Dask scheduler (tcp://host:8786); unset: an in-process LocalCluster."
    )
    dask_workers: int = Field(0, ge=0, description="Worker processes of the LocalCluster; 0: one per CPU core.")
    dask_worker_nice: int = Field(
        10, ge=0, le=19, description="OS scheduling niceness of the LocalCluster's workers (0: the API's own)."
    )
    max_queued_jobs: int = Field(64, ge=1, description="Jobs queued (not running) beyond which POST /v1/jobs is 503.")
    max_running_jobs: int = Field(0, ge=0, description="Jobs run at once; 0: two per worker of the cluster.")
    max_sweep_children: int = Field(1024, ge=1, description="Most child jobs one sweep may expand to.")
    max_sweep_samples: int = Field(1 << 34, ge=1, description="Most samples of all a sweep's children together.")
    job_deadline_s: float = Field(3600.0, gt=0, description="Wall time after which a running job fails, seconds.")
    request_deadline_s: float = Field(300.0, gt=0, description="Wall time after which a synchronous capture stops, s.")
    slot_wait_s: float = Field(2.0, ge=0, description="Most wait of a synchronous request for a slot before 503, s.")
    sync_max_samples: int = Field(
        1 << 25, ge=1, description="Samples above which a synchronous capture or display is answered 202 with a job."
    )
    retention_age_s: float = Field(7 * 86400.0, gt=0, description="Finished jobs older than this are deleted, seconds.")
    retention_max_bytes: int = Field(
        10 << 30, ge=0, description="Most bytes of stored results; the oldest are evicted first beyond it."
    )
    shutdown_timeout_s: float = Field(10.0, ge=0, description="Graceful stop: most seconds SIGTERM waits for work.")
    drjit_libllvm_path: str | None = Field(
        None,
        validation_alias=AliasChoices("DRJIT_LIBLLVM_PATH"),
        description="libLLVM 19 for Mitsuba's LLVM variant (Dr.Jit's own "
        "variable; searched in the usual places when unset).",
    )

    def limits(self) -> Limits:
        """The engine's cost limits from these settings."""
        return Limits(**{name: getattr(self, name) for name in Limits.model_fields})

    def scenes3d_config(self) -> Scene3DConfig:
        """The 3-D scene layer's configuration (:class:`service.scenes3d.config.Scene3DConfig`) from these
        settings."""
        return Scene3DConfig(
            asset_dir=self.asset_dir,
            max_asset_bytes=self.max_asset_bytes,
            max_asset_pixels=self.max_asset_pixels,
            max_asset_elements=self.max_asset_elements,
            max_assets_total_bytes=self.max_assets_total_bytes,
            variant=self.mitsuba_variant,
            llvm_path=self.drjit_libllvm_path or None,
            batch_rays=self.mitsuba_batch,
            drjit_batch_rays=self.mitsuba_drjit_batch,
            drjit_freeze=self.mitsuba_drjit_freeze,
            scalar_max_rays=self.mitsuba_scalar_max_rays,
            cache_scenes=self.mitsuba_cache,
        )


def health_report() -> dict:
    """GET /v1/health's body: ``{"status": "ok"}``, plus ``version`` and ``mitsuba_version`` when
    ``expose_versions`` is set (read from the installed packages' metadata; Mitsuba is not imported)."""
    out: dict = {"status": "ok"}
    if get_settings().expose_versions:
        try:
            mitsuba = version("mitsuba")
        except PackageNotFoundError:
            mitsuba = None
        out.update(version=VERSION, mitsuba_version=mitsuba)
    return out


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The settings of this process, read from the environment the first time they are asked for.

    Reading them also configures the 3-D scene layer (:func:`service.scenes3d.config.configure`, which
    reads no environment itself) unless it was configured explicitly before."""
    settings = Settings()
    if not is_configured():
        configure(settings.scenes3d_config())
    return settings
