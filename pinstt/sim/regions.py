"""Regions as plain JSON dicts for logs, scenes and plots.

Accepts the STL IR's shapes (``Ball``, ``Box``, ``Cylinder``, ``HalfSpace``, ``Union_``, read by
their attributes, so this module does not depend on the parser) or dicts already in the plain
form ``{shape: ball|box|cylinder|halfspace, center, radius | half | axis, color?}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pinstt.errors import ConfigError

#: RGBA by role, guessed from the region's name when no colour is given.
ROLE_COLORS = {"obstacle": (0.85, 0.2, 0.2, 0.45), "start": (0.2, 0.7, 0.3, 0.45),
               "goal": (0.2, 0.4, 0.9, 0.45), "target": (0.95, 0.6, 0.1, 0.45)}


def role_of(name: str) -> str:
    """obstacle / start / goal / target from conventional names (O, Obs, X; S; G, Goal; T1...)."""
    low = name.lower()
    if low.startswith(("o", "x", "unsafe", "avoid")) or "obs" in low:
        return "obstacle"
    if low.startswith(("s", "init")):
        return "start"
    if low.startswith(("goal", "g")):
        return "goal"
    return "target"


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


def region_primitives(regions: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    """``{name: shape}`` -> list of plain primitive dicts, each with ``name``, ``role``, ``color``."""
    out = []
    for name, shape in (regions or {}).items():
        for prim in _primitive(str(name), shape):
            prim.setdefault("role", role_of(str(name)))
            prim.setdefault("color", list(ROLE_COLORS.get(prim["role"], ROLE_COLORS["target"])))
            out.append(prim)
    return out
