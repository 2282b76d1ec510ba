"""Strict scalar types for request specifications: a boolean is not a number and a number is not a boolean.

pydantic's lax mode turns ``true`` into 1 for an integer field, ``0`` into False for a boolean, ``4.0`` and
``"4"`` into the integer 4 and ``"1.5"`` into a float.  A request is a contract: the request models of
:mod:`service.app.requests`, :mod:`sensor_models.spec` and :mod:`display_models.spec` run
:func:`strict_scalars` before validating (``model_validator(mode="before")``), which refuses

- for a ``bool`` field: anything but ``true``/``false``;
- for an ``int`` field: booleans, floats (also integral ones such as ``4.0``) and strings;
- for a ``float`` field: booleans, strings and nonzero magnitudes below :data:`TINY` (1e-30: subnormal
  numbers make products underflow to 0 and quotients overflow); integers are numbers and stay accepted;

inside tuples, lists, dicts and unions of these too.  Literal choices, strings and nested models keep their
own validation.  NumPy scalars count as the Python numbers they stand for (the Python API accepts them).
"""

from __future__ import annotations

import numbers
import types
import typing
from typing import Any

import numpy as np
from pydantic import BaseModel
from pydantic_core import PydanticCustomError

__all__ = ["STRICT_ERROR", "accepts", "strict_scalars"]

#: pydantic error type of a value of the wrong JSON type (its context's ``field`` is the field's name)
STRICT_ERROR = "strict_type"

#: the smallest nonzero magnitude of a number in a request (no quantity of the service is smaller in its unit;
#: subnormal numbers such as 5e-324 make products underflow to 0 and quotients overflow)
TINY = 1e-30

_UNION_TYPES = (typing.Union, types.UnionType)


def _is_bool(v: Any) -> bool:
    return isinstance(v, (bool, np.bool_))


def _is_int(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not _is_bool(v)


def _is_real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not _is_bool(v) and not (v and abs(float(v)) < TINY)


def accepts(tp: Any, v: Any, depth: int = 0) -> bool:
    """Whether ``v`` has a JSON type ``tp`` admits (bool for bool, integer for int, number for float); True
    for whatever is not this module's concern (pydantic validates it)."""
    if depth > 8 or tp is Any:
        return True
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return accepts(typing.get_args(tp)[0], v, depth + 1)
    if origin in _UNION_TYPES:
        return any(accepts(a, v, depth + 1) for a in typing.get_args(tp))
    if tp is type(None):
        return v is None
    if tp is bool:
        return _is_bool(v)
    if tp is int:
        return _is_int(v)
    if tp is float:
        return _is_real(v)
    if origin in (list, tuple, set, frozenset) and isinstance(v, (list, tuple)):
        args = typing.get_args(tp)
        if not args:
            return True
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(args) != len(v):
                return True  # the length error is pydantic's
            return all(accepts(a, x, depth + 1) for a, x in zip(args, v))
        item = args[0]
        if item is float:  # the common large case: numbers only
            return not any(
                type(x) is bool or isinstance(x, (str, np.bool_)) or (type(x) is float and x and abs(x) < TINY)
                for x in v
            )
        return all(accepts(item, x, depth + 1) for x in v)
    if origin is dict and isinstance(v, dict):
        args = typing.get_args(tp)
        return len(args) != 2 or all(accepts(args[1], x, depth + 1) for x in v.values())
    return True


def _label(tp: Any) -> str:
    if tp is bool:
        return "a boolean (true or false)"
    if tp is int:
        return "an integer"
    if tp is float:
        return f"a number (0 or of magnitude ≥ {TINY:g}: smaller ones underflow in products)"
    return "a value of the documented type"


def _describe(v: Any) -> str:
    if _is_bool(v):
        return "a boolean"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, numbers.Real):
        return repr(v)
    return type(v).__name__


def strict_scalars(cls: type[BaseModel], data: Any) -> Any:
    """``model_validator(mode="before")`` body: ``data`` unchanged, or a :data:`STRICT_ERROR` error whose
    context names the first field (``field``) whose value has the wrong JSON type and what was expected."""
    if not isinstance(data, dict):
        return data
    fields = cls.model_fields
    for name, value in data.items():
        field = fields.get(name) if isinstance(name, str) else None
        if field is None or value is None or name == "kind":
            continue
        tp = field.annotation
        if not accepts(tp, value):
            base = typing.get_args(tp)[0] if typing.get_origin(tp) in _UNION_TYPES else tp
            if isinstance(value, (list, tuple, dict)):
                msg = "an element has the wrong type (booleans, numbers and strings differ)"
            else:
                msg = f"expected {_label(base)}, got {_describe(value)}"
            raise PydanticCustomError(STRICT_ERROR, "{field}: {message}", {"field": name, "message": msg})
    return data
