"""The warm start's declared waypoints, read and checked without torch (``pinstt sample`` and
``plan`` refuse bad ones up front, as train would later)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.case.config import CaseConfig
from pinstt.errors import ConfigError
from pinstt.stl import ir


@dataclass(frozen=True)
class Waypoint:
    """The centre is at ``point`` over [t, t + hold]; ``stop``: zero velocity there."""

    t: float
    point: np.ndarray
    hold: float = 0.0
    stop: bool = False


def _where(case: CaseConfig, i: int) -> str:
    return f"{case.path}: key 'training.warm_start.waypoints.{i}'"


def _region_centre(spec: ir.Spec, name: str, where: str) -> np.ndarray:
    regions = dict(spec.regions)
    if name not in regions:
        raise ConfigError(f"{where}: unknown region {name!r} (declared: {', '.join(regions)})")
    shapes = ir.shapes_of(regions[name])
    if len(shapes) != 1 or not isinstance(shapes[0], (ir.Ball, ir.Box)):
        raise ConfigError(f"{where}: region {name!r} is not a single ball or box; give a point")
    return np.asarray(shapes[0].center, dtype=float)


def _agent_point(spec: ir.Spec, value: Any, where: str) -> np.ndarray:
    """One agent's position from a region name or a point."""
    if isinstance(value, str):
        return _region_centre(spec, value, where)
    point = np.asarray(value, dtype=float)
    if point.shape != (spec.layout.agent_dim,):
        raise ConfigError(f"{where}: expected {spec.layout.agent_dim} numbers per agent, got "
                          f"{value!r}")
    return point


def resolve_point(spec: ir.Spec, x0: np.ndarray, entry: dict[str, Any], where: str) -> np.ndarray:
    """The flat (dim,) centre a waypoint entry names."""
    layout = spec.layout
    k, n = layout.n_agents, layout.agent_dim
    if ("at" in entry) == ("formation" in entry):
        raise ConfigError(f"{where}: give exactly one of 'at' and 'formation'")
    if "formation" in entry:
        form = entry["formation"]
        if k < 2 or not isinstance(form, dict) or "centre" not in form:
            raise ConfigError(f"{where}: 'formation: {{centre: [...], scale: s}}' needs a "
                              "multi-agent spec and a centre")
        centre = _agent_point(spec, form["centre"], where)
        shape = x0.reshape(k, n)
        offsets = (shape - shape.mean(0)) * float(form.get("scale", 1.0))
        return (centre + offsets).reshape(-1)
    at = entry["at"]
    if k >= 2 and isinstance(at, list) and len(at) == k \
            and all(isinstance(a, (str, list)) for a in at):
        return np.concatenate([_agent_point(spec, a, where) for a in at])
    if isinstance(at, str):
        if k >= 2:
            raise ConfigError(f"{where}: a multi-agent waypoint needs one region or point per "
                              "agent (or 'formation:')")
        return _region_centre(spec, at, where)
    point = np.asarray(at, dtype=float)
    if point.shape != (layout.dim,):
        raise ConfigError(f"{where}: expected {layout.dim} numbers, got {at!r}")
    return point


def parse_waypoints(spec: ir.Spec, case: CaseConfig, x0: np.ndarray) -> list[Waypoint]:
    """The declared waypoints, checked: times increasing, inside [0, t_f]."""
    settings = case.training["warm_start"]
    entries = settings.get("waypoints") or []
    if len(entries) < 1:
        raise ConfigError(f"{case.path}: key 'training.warm_start.waypoints' needs at least one "
                          "waypoint")
    out: list[Waypoint] = []
    end = -math.inf
    for i, entry in enumerate(entries):
        where = _where(case, i)
        t, hold = float(entry["t"]), float(entry.get("hold", 0.0))
        if t < end or t + hold > spec.horizon + 1e-9:
            raise ConfigError(f"{where}: time {t:g} (hold {hold:g}) must follow the previous "
                              f"waypoint's end ({end:g}) and stay within the horizon "
                              f"{spec.horizon:g} s")
        out.append(Waypoint(t, resolve_point(spec, x0, entry, where), hold,
                            bool(entry.get("stop", False)) or hold > 0))
        end = t + hold
    return out


