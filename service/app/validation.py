"""Naming the field of a validation error: the one place that turns pydantic locations into dotted paths."""

from __future__ import annotations

import typing
from functools import lru_cache
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from display_models.spec import DisplaySpec
from service.app import requests as spec
from service.engine.errors import InputError
from service.engine.strict import STRICT_ERROR

__all__ = ["field_error", "validated"]

M = TypeVar("M", bound=BaseModel)


@lru_cache(maxsize=1)
def _union_tags() -> dict[str, set[str]]:
    """Tags of the discriminated unions in the request specs, by the field holding the union (pydantic puts
    the tag into locations right after that field: ``scene.<kind>.…``, ``display.<kind>.…``)."""
    tags: dict[str, set[str]] = {}
    for field, union in (
        ("scene", spec.SceneSpec),
        ("display", DisplaySpec),
        ("sensor", spec.SensorSpec),
        ("optics", spec.OpticsSpec),
    ):
        for model in typing.get_args(typing.get_args(union)[0]):
            model = typing.get_args(model)[0] if typing.get_args(model) else model  # Annotated[Model, Tag]
            tags.setdefault(field, set()).update(typing.get_args(model.model_fields["kind"].annotation))
    return tags


_TYPE_LABELS = {"float", "int", "str", "bool", "list", "dict", "tuple"}


def _is_type_label(part: str) -> bool:
    """pydantic names the member of a non-discriminated union it tried (``float``, ``list[float]``)."""
    return part in _TYPE_LABELS or ("[" in part and part.split("[")[0] in _TYPE_LABELS) or part.startswith("function-")


def _field(loc) -> str:
    """Dotted field path from a pydantic location, without the body prefix and union tags."""
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path"):
        parts = parts[1:]
    out = [
        p
        for i, p in enumerate(parts)
        if not (i > 0 and p in _union_tags().get(parts[i - 1], ())) and not _is_type_label(p)
    ]
    return ".".join(out) or "body"


def field_error(err: dict) -> tuple[str, str]:
    """(field, message) of one pydantic error dict; a wrong or missing discriminator names ``<union>.kind``."""
    field = _field(err.get("loc", ()))
    if err.get("type") == STRICT_ERROR:  # raised by the model, about one of its fields
        field = ".".join(p for p in (field if field != "body" else "", err["ctx"]["field"]) if p)
        return field, err["ctx"]["message"]
    if err.get("type") in ("union_tag_invalid", "union_tag_not_found"):
        field += ".kind"
    return field, err.get("msg", "invalid")


def validated(model: type[M], request: Any) -> M:
    """``request`` as a ``model`` instance: returned as is if it already is one, else validated; the first
    validation error becomes an :class:`InputError` naming its field."""
    if isinstance(request, model):
        return request
    try:
        return model.model_validate(request)
    except ValidationError as exc:
        raise InputError(*field_error(exc.errors()[0])) from None
