"""What the service knows about scenes: every scene kind, the built-in 3-D scenes with the rules and limits
of scene descriptions, and the asset store 3-D scenes name their files from.

Plain functions returning JSON-ready dicts; the HTTP layer only encodes them.
"""

from __future__ import annotations

import typing

from service.app.requests import SceneSpec
from service.app.settings import get_settings
from service.engine.errors import LimitError
from service.scenes3d import assets, limits
from service.scenes3d.builtin_scenes import BUILTINS, builtin_entry
from service.scenes3d.plugins import PLUGINS
from service.scenes3d.renderer import batch_rays, renderer, scalar_max_rays

__all__ = [
    "UnknownAssetError",
    "UnknownSceneError",
    "asset_entry",
    "asset_list",
    "check_upload_size",
    "clean_leftovers",
    "commit_upload",
    "max_upload_bytes",
    "scene_entry",
    "scene_kinds",
    "scene_list",
    "store_asset",
    "upload_part_path",
]


class UnknownSceneError(LookupError):
    """No built-in 3-D scene has that name."""


class UnknownAssetError(LookupError):
    """No uploaded asset has that id."""


def scene_kinds() -> list[str]:
    """Every ``scene.kind`` a capture accepts, sorted."""
    return sorted(
        k
        for m in typing.get_args(typing.get_args(SceneSpec)[0])
        for k in typing.get_args(m.model_fields["kind"].annotation)
    )


def _builtin_assets() -> dict[str, str]:
    return {f"builtin:{n}": d for n, (_, d, _) in assets.BUILTIN_ASSETS.items()}


def scene_list() -> dict:
    """Scene kinds and, for 3-D scenes, the built-ins, plugin types, file rules, limits and the renderer."""
    get_settings()  # the 3-D layer's configuration comes from the settings
    r = renderer()
    return {
        "kinds": scene_kinds(),
        "mitsuba": {
            "builtin": [builtin_entry(n) for n in BUILTINS],
            "builtin_assets": _builtin_assets(),
            "plugins": {c: sorted(t) for c, t in PLUGINS.items()},
            "files": 'a \'filename\' must be "asset:<id>" (POST /v1/assets) or "builtin:<name>"; any other '
            "file name, path, URL or <include> is refused",
            "limits": {
                "depth": limits.MAX_DEPTH,
                "nodes": limits.MAX_NODES,
                "list_length": limits.MAX_LIST,
                "string_length": limits.MAX_STRING,
                "xml_bytes": limits.MAX_XML_BYTES,
                "xml_expanded_chars": limits.MAX_EXPANDED_CHARS,
                "max_depth": limits.MAX_PATH_DEPTH,
                "asset_bytes": assets.max_asset_bytes(),
                "scalar_fallback_rays": scalar_max_rays(),
            },
            # no versions or library file names here (GET /v1/health reports versions when enabled)
            "renderer": {"variant": r.variant, "reason": r.public_reason, "batch_rays": batch_rays()},
        },
    }


def scene_entry(name: str) -> dict:
    """One built-in 3-D scene with its scene dictionary; :class:`UnknownSceneError` if there is none."""
    if name not in BUILTINS:
        raise UnknownSceneError(f"no built-in scene {name!r}; known: {', '.join(BUILTINS)}")
    return builtin_entry(name)


def max_upload_bytes() -> int:
    """Largest asset upload, bytes (checked while the body arrives)."""
    get_settings()
    return assets.max_asset_bytes()


def check_upload_size(size_bytes: int) -> None:
    """Refuse (LimitError naming ``body``) an upload that has grown past :func:`max_upload_bytes`."""
    limit = max_upload_bytes()
    if size_bytes > limit:
        raise LimitError("body", f"the asset exceeds {limit} bytes")


def store_asset(data: bytes, fmt: str | None) -> dict:
    """Check and store an uploaded file; its metadata, with the ``id`` scenes name it by."""
    get_settings()
    return assets.store(data, fmt).to_dict()


def upload_part_path() -> str:
    """A fresh part file in the service's asset directory to stream an upload into (:func:`commit_upload`)."""
    get_settings()
    return assets.part_path()


def commit_upload(part: str, fmt: str | None) -> dict:
    """Check and store the upload streamed into ``part`` (removed in every case); its metadata.  Blocking:
    reads and checks the whole file (run it off the event loop)."""
    get_settings()
    return assets.store_file(part, fmt).to_dict()


def clean_leftovers() -> list[str]:
    """Remove what killed processes left in the asset directory (partial uploads, scratch files)."""
    get_settings()
    return assets.clean_leftovers()


def asset_list() -> dict:
    """The uploaded assets and the built-in ones."""
    get_settings()
    return {"assets": [a.to_dict() for a in assets.list_assets()], "builtin": _builtin_assets()}


def asset_entry(asset_id: str) -> dict:
    """One uploaded asset's metadata; :class:`UnknownAssetError` if there is none."""
    get_settings()
    a = assets.info(asset_id if asset_id.startswith("asset:") else "asset:" + asset_id)
    if a is None:
        raise UnknownAssetError(f"no asset {asset_id[:80]!r}")
    return a.to_dict()
