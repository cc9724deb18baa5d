"""Defaults derived from the task on load (docs/case-settings.md, "Derived defaults").

What a case leaves out of ``tube:`` and ``training:`` is filled here from the robot's limits
and the parsed spec, so a user states only the limits, x0 and the formula, and every stage
(which all load the case the same way) sees the same numbers:

* ``tube.L_c``, ``tube.L_r``: from the velocity limit and what the tracking proof's feas1
  leaves of it after the funnel (point-mass models; the arm needs them stated);
* ``tube.grid_spacing``: the largest round divisor of every interval bound and the horizon that
  keeps the verifier's inflation ``(L_c + L_r) D / 2`` small against the regions;
* ``tube.width``, ``tube.depth``: from the horizon (a longer task has more turns to bend along);
* ``training.max_epochs``, ``training.patience``: from the horizon;
* ``training.learning_rate``, ``training.soft_temperature``: by whether training starts from a
  warm start (a plan or waypoints), which only ``pinstt train`` knows (:func:`schedule`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.errors import ConfigError
from pinstt.case.robots import robot

#: share of the speed feas1 leaves that the radius may change at (the rest is L_c's): a tube
#: that follows a plan keeps a nearly constant radius, so little is given to it
RADIUS_SHARE = 0.1
#: share of what remains after L_r that L_c takes: all of it but a small reserve for the
#: sampled-data part of the tracking proof (training holds the speed to (1 - rate_margin) L_c
#: besides)
SPEED_SHARE = 0.95
#: grid spacings tried, largest first (round numbers keep every bound a whole multiple)
SPACINGS = (1.0, 0.5, 0.25, 0.2, 0.1, 0.05, 0.025, 0.02, 0.01, 0.005, 0.002, 0.001)
#: the verifier's inflation (L_c + L_r) D / 2 may use at most this many metres ...
INFLATION_CAP = 0.04
#: ... and at most this fraction of the smallest region's radius or half-width
INFLATION_SHARE = 0.1
#: at least this many grid cells over the horizon (the tracking term acts on the grid)
MIN_CELLS = 200
#: horizons up to this many seconds get the small network, longer ones the larger
LONG_TASK = 100.0


#: a cold start: a large step and a smooth robustness, so every part of the task pulls at once
COLD_LEARNING_RATE, COLD_SOFT_TEMPERATURE = 0.03, 0.25
#: after a warm start: a small step that keeps the fit (Adam's first steps move every weight by
#: about the step) and the exact robustness, whose gradient the fitted tube already follows
WARM_LEARNING_RATE, WARM_SOFT_TEMPERATURE = 0.003, 0.0


def schedule(training: dict[str, Any], warm: bool) -> tuple[float, float]:
    """(learning_rate, soft_temperature) of training: the stated ones, else the cold or warm
    defaults."""
    lr = training.get("learning_rate")
    temp = training.get("soft_temperature")
    if lr is None:
        lr = WARM_LEARNING_RATE if warm else COLD_LEARNING_RATE
    if temp is None:
        temp = WARM_SOFT_TEMPERATURE if warm else COLD_SOFT_TEMPERATURE
    return float(lr), float(temp)


def _parse(spec_path: Path) -> Any:
    """The spec, or None when it cannot be read (the stage reports that error itself)."""
    from pinstt.errors import PinsttError
    from pinstt.stl import parse_file

    try:
        return parse_file(spec_path)
    except PinsttError:
        return None


def _smallest(value: Any) -> float:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    return float(np.min(arr))


def default_rates(data: dict[str, Any], agent_dim: int) -> tuple[float, float] | None:
    """(L_c, L_r) from the velocity limit: feas1 needs ``|c_i'| + (|r'| + beta) zeta + gamma_i
    <= vbar_i``; of what a tube at rest leaves, ``RADIUS_SHARE`` goes to L_r and
    ``SPEED_SHARE`` of the rest to L_c. None for the arm or without a velocity limit."""
    system, ctrl = data["system"], data["controller"]
    if not robot(system.get("model")).point_mass or "velocity_limit" not in system \
            or "p_v" not in ctrl:
        return None
    vbar = _smallest(system["velocity_limit"])
    if ctrl.get("velocity_limit") is not None:
        vbar = min(vbar, _smallest(ctrl["velocity_limit"]))
    gamma = float(np.max(np.atleast_1d(np.asarray(ctrl["p_v"], dtype=float))))
    kappa = float(ctrl.get("kappa", 1.5))
    beta, zeta = kappa * gamma * math.sqrt(agent_dim), 1.0 / kappa
    avail = vbar - gamma - beta * zeta
    if avail <= 0:
        return None  # 'pinstt design' and the certificate say why; L_c, L_r must be stated
    l_r = float(f"{RADIUS_SHARE * avail:.2g}")
    l_c = float(f"{SPEED_SHARE * (avail - zeta * l_r):.2g}")
    return l_c, l_r


def smallest_feature(spec: Any) -> float:
    """Smallest radius or half-width of a ball, box or cylinder region (inf if none)."""
    from pinstt.stl import ir

    sizes = [math.inf]
    for _, shape in spec.regions:
        for s in ir.shapes_of(shape):
            if isinstance(s, ir.Box):
                sizes.append(min(s.half))
            elif hasattr(s, "radius"):
                sizes.append(float(s.radius))
    return min(sizes)


def default_grid_spacing(spec: Any, l_c: float, l_r: float) -> float:
    """Largest of SPACINGS dividing every interval bound and the horizon, with the inflation
    within INFLATION_CAP and INFLATION_SHARE of the smallest region, and MIN_CELLS cells."""
    from pinstt.stl import ir

    bounds = sorted(ir.interval_bounds(spec.formula) | {spec.horizon})
    cap = min(INFLATION_CAP, INFLATION_SHARE * smallest_feature(spec))
    for d in SPACINGS:
        divides = all(abs(v / d - round(v / d)) < 1e-9 * max(1.0, v / d) for v in bounds)
        if divides and (l_c + l_r) * d / 2 <= cap and spec.horizon / d >= MIN_CELLS - 1e-9:
            return d
    return SPACINGS[-1]


def default_network(horizon: float) -> tuple[int, int]:
    """(width, depth): 32 x 2 up to LONG_TASK seconds (a plan-fitted path of a few segments needs
    no more), 64 x 3 beyond."""
    return (32, 2) if horizon <= LONG_TASK else (64, 3)


def default_epochs(horizon: float) -> tuple[int, int]:
    """(max_epochs, patience), growing with the horizon from 5000 and 400 at 20 s."""
    scale = max(1.0, horizon / 20.0)
    return int(min(5000 * scale, 30000)), int(min(400 * math.sqrt(scale), 1500))


def derive_defaults(data: dict[str, Any], spec_path: Path, path: Path) -> None:
    """Fill the derived keys the case ``data`` (defaults merged) leaves out."""
    tube, training = data["tube"], data["training"]
    spec = _parse(spec_path)
    agent_dim = spec.layout.agent_dim if spec is not None else len(data["system"]["initial_state"])
    if "L_c" not in tube or "L_r" not in tube:
        rates = default_rates(data, agent_dim)
        if rates is None:
            missing = "L_c" if "L_c" not in tube else "L_r"
            raise ConfigError(f"{path}: key 'tube.{missing}' is required here: it is derived only "
                              "for the point-mass models, from system.velocity_limit, when the "
                              "funnel leaves room under it (see 'pinstt design')")
        tube.setdefault("L_c", rates[0])
        tube.setdefault("L_r", rates[1])
    horizon = float(spec.horizon) if spec is not None else 20.0
    if "grid_spacing" not in tube:
        tube["grid_spacing"] = (default_grid_spacing(spec, float(tube["L_c"]), float(tube["L_r"]))
                                if spec is not None else 0.05)
    width, depth = default_network(horizon)
    tube.setdefault("width", width)
    tube.setdefault("depth", depth)
    epochs, patience = default_epochs(horizon)
    training.setdefault("max_epochs", epochs)
    training.setdefault("patience", patience)
