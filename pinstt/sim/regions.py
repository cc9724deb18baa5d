"""Regions as plain JSON dicts for logs, scenes and plots.

Accepts the STL IR's shapes (``Ball``, ``Box``, ``Cylinder``, ``HalfSpace``, ``Union_``, read by
their attributes, so this module does not depend on the parser) or dicts already in the plain
form ``{shape: ball|box|cylinder|halfspace, center, radius | half | axis, color?}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pinstt.errors import ConfigError

#: RGBA by role (pinstt.stl.roles: what the formula does with the region)
ROLE_COLORS = {"start": (0.2, 0.7, 0.3, 0.45), "target": (0.2, 0.4, 0.9, 0.45),
               "condition": (0.95, 0.6, 0.1, 0.45), "avoid": (0.85, 0.2, 0.2, 0.45),
               "unused": (0.6, 0.6, 0.6, 0.35)}
#: legend text of each role
ROLE_LABELS = {"start": "start (holds at t = 0)", "target": "target (reached or stayed in)",
               "condition": "condition (left of ->)", "avoid": "avoided (under !)",
               "unused": "not in the formula"}
#: roles of logs written before roles came from the formula
_OLD_ROLES = {"obstacle": "avoid", "goal": "target"}


def role_name(prim: Mapping[str, Any]) -> str:
    """A primitive's role, reading the names of older logs as today's."""
    role = str(prim.get("role", "unused"))
    return _OLD_ROLES.get(role, role)


def _primitive(name: str, shape: Any) -> list[dict[str, Any]]:
    """The plain dicts of one shape (a union gives several)."""
    if isinstance(shape, Mapping):
        if "shape" not in shape:
            raise ConfigError(f"region {name!r}: a plain region needs a 'shape' key")
        return [{"name": name, **{k: v for k, v in shape.items()}}]
    if hasattr(shape, "parts"):
        return [p for part in shape.parts for p in _primitive(name, part)]
    if hasattr(shape, "normal"):
        return [{"name": name, "shape": "halfspace", "normal": list(shape.normal),
                 "offset": float(shape.offset)}]
    if hasattr(shape, "axis"):
        return [{"name": name, "shape": "cylinder", "axis": int(shape.axis),
                 "center": [float(v) for v in shape.center], "radius": float(shape.radius)}]
    if hasattr(shape, "half"):
        return [{"name": name, "shape": "box", "center": [float(v) for v in shape.center],
                 "half": [float(v) for v in shape.half]}]
    if hasattr(shape, "radius"):
        return [{"name": name, "shape": "ball", "center": [float(v) for v in shape.center],
                 "radius": float(shape.radius)}]
    raise ConfigError(f"region {name!r}: cannot draw a {type(shape).__name__}")


def region_primitives(regions: Mapping[str, Any] | None,
                      roles: Mapping[str, str] | None = None) -> list[dict[str, Any]]:
    """``{name: shape}`` -> list of plain primitive dicts, each with ``name``, ``role``, ``color``.

    ``roles`` ({name: role}, :func:`pinstt.stl.roles.region_roles`) says what the formula does
    with each region; a region it does not name is drawn as ``unused``."""
    out = []
    for name, shape in (regions or {}).items():
        for prim in _primitive(str(name), shape):
            prim.setdefault("role", (roles or {}).get(str(name), "unused"))
            prim.setdefault("color", list(ROLE_COLORS.get(role_name(prim), ROLE_COLORS["unused"])))
            out.append(prim)
    return out
