"""Sensorium: physical simulation of imagers and displays.

The Python API is :func:`capture` and :func:`display` (from :mod:`service.app`); the HTTP layer in
``api/`` and the command line (``python -m service``) call the same functions.  Layers, top to bottom:
``service.app`` → ``sensor_models`` / ``display_models`` / ``service.scenes3d`` → ``service.engine``.
"""

__all__ = ["capture", "display"]


def __getattr__(name: str):
    # lazy, so that importing the engine layer does not import the application layer above it
    if name in __all__:
        from service import app  # noqa: PLC0415  (lazy: see above)

        return getattr(app, name)
    raise AttributeError(f"module 'service' has no attribute {name!r}")
