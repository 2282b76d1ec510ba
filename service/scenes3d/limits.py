"""Limits of a 3-D scene description: how large and how deep a description may be before it is refused.

They bound the work and memory that checking, XML parsing and Mitsuba's own loading may take for one
request (descriptions arrive over HTTP).  Exceeding one raises :class:`service.engine.errors.LimitError`
(HTTP 413) naming the offending property; ``GET /v1/scenes`` lists them.  All are dimensionless counts
except :data:`MAX_XML_BYTES` (bytes) and :data:`MAX_ABS` (the magnitude of any number, in the number's own
unit: metres, degrees, W·sr⁻¹·m⁻²·nm⁻¹, ...).
"""

from __future__ import annotations

__all__ = [
    "MAX_ABS",
    "MAX_DEPTH",
    "MAX_EXPANDED_CHARS",
    "MAX_LIST",
    "MAX_NODES",
    "MAX_PATH_DEPTH",
    "MAX_STRING",
    "MAX_TRANSFORM_OPS",
    "MAX_XML_BYTES",
]

#: nesting of objects and properties (XML: of elements)
MAX_DEPTH = 16
#: objects and properties together (XML: elements)
MAX_NODES = 20000
#: numbers in one list
MAX_LIST = 65536
#: characters in one string
MAX_STRING = 1024
#: bytes of one XML document (UTF-8)
MAX_XML_BYTES = 4 * 1024 * 1024
#: characters of all attribute values of one XML document after ``$name`` parameters are replaced by their
#: ``<default>`` values (checked before expanding)
MAX_EXPANDED_CHARS = MAX_XML_BYTES
#: largest integrator ``max_depth`` (path length, in scattering events; unbounded paths are refused)
MAX_PATH_DEPTH = 64
#: magnitude of any number
MAX_ABS = 1e12
#: operations in one transform
MAX_TRANSFORM_OPS = 64
