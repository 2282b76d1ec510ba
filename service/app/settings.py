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

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from service.engine.limits import Limits

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "VERSION", "Settings", "get_settings"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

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
    mitsuba_variant: str = Field(
        "auto",
        pattern="^(auto|llvm_ad_spectral|scalar_spectral)$",
        description="Mitsuba variant for 3-D scenes: auto (LLVM where a libLLVM 19 "
        "loads, else scalar), llvm_ad_spectral or scalar_spectral.",
    )
    mitsuba_batch: int = Field(1 << 18, ge=1024, description="Rays per Mitsuba call (fixed batch shape).")
    mitsuba_scalar_max_rays: int = Field(
        1 << 20, ge=1, description="Most rays one request may trace with the scalar_spectral fallback."
    )
    drjit_libllvm_path: str | None = Field(
        None,
        validation_alias=AliasChoices("DRJIT_LIBLLVM_PATH"),
        description="libLLVM 19 for Mitsuba's LLVM variant (Dr.Jit's own "
        "variable; searched in the usual places when unset).",
    )

    def limits(self) -> Limits:
        """The engine's cost limits from these settings."""
        return Limits(**{name: getattr(self, name) for name in Limits.model_fields})


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The settings of this process, read from the environment the first time they are asked for."""
    return Settings()
