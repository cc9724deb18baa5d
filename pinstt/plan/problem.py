"""Planning problem of a case: start, per-axis limits, workspace box, floor, check step."""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Any

import numpy as np

from pinstt.case.config import CaseConfig
from pinstt.errors import ConfigError
from pinstt.plan.geometry import shape_extent, shape_size
from pinstt.stl import ir


def initial_point(spec: ir.Spec, case: CaseConfig) -> np.ndarray:
    """The declared x0 as a flat (dim,) array (the tube's start state, pinstt.certify.task)."""
    from pinstt.certify.task import initial_state

    return initial_state(spec, case)


def flat_limit(value: Any, layout: ir.SignalLayout, key: str, case: CaseConfig) -> np.ndarray:
    """A scalar, per-agent-axis or per-flat-axis limit as a (dim,) array."""
    if value is None:
        raise ConfigError(f"{case.path}: the planner needs {key} (per axis)")
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        return np.full(layout.dim, float(arr[0]))
    if arr.size == layout.agent_dim:
        return np.tile(arr, layout.n_agents)
    if arr.size == layout.dim:
        return arr
    raise ConfigError(f"{case.path}: key '{key}' has {arr.size} entries, expected 1, "
                      f"{layout.agent_dim} or {layout.dim}")


def speed_limits(spec: ir.Spec, case: CaseConfig,
                 settings: dict[str, Any]) -> tuple[np.ndarray, float]:
    """Per-axis speed bound of the plan (the robot's limit) and a bound on each agent's 2-norm
    speed: plan.speed_limit, by default (1 - rate_margin) L_c, the bound the tube holds each
    agent's centre speed ||dc_i/dt|| to."""
    vmax = flat_limit(case.system.get("velocity_limit"), spec.layout, "system.velocity_limit",
                      case)
    if settings.get("speed_limit") is not None:
        cap = float(settings["speed_limit"])
    else:
        l_c = float(case.tube["L_c"]) * (1.0 - float(case.tube["rate_margin"]))
        cap = l_c
    if spec.layout.agent_dim not in (2, 3):   # no polygon of the norm: per axis, cap / sqrt(n)
        return np.minimum(vmax, cap / math.sqrt(spec.layout.agent_dim)), cap
    return np.minimum(vmax, cap), cap


#: share of the input's margin over the disturbance (feas2's bound) a plan's acceleration may
#: use: the zero-order hold tightens that bound (see 'pinstt design'), the tube fitted to the plan
#: overshoots its rest-to-rest acceleration steps, and its radius adds its own part
PLAN_ACCEL_SHARE = 0.5
#: the same share for the smooth encoding (pinstt.plan.spline): its acceleration changes in
#: steps too, but it never reverses to a stop at a corner, so the fit overshoots less
SMOOTH_ACCEL_SHARE = 0.7


def acceleration_limits(spec: ir.Spec, case: CaseConfig,
                        share: float = PLAN_ACCEL_SHARE) -> np.ndarray:
    """Per-axis acceleration bound of the plan: the robot's limit, and for the feedforward law
    at most ``share`` (PLAN_ACCEL_SHARE) of (1 - rate_margin) (Psi(1) taubar / m_hi - wbar), feas2's bound on
    what the tube's reference may use, so the tube fitted to the plan can be tracked provably.
    (numpy only: the planner does not import torch.)"""
    amax = flat_limit(case.system.get("acceleration_limit"), spec.layout,
                      "system.acceleration_limit", case)
    if case.controller.get("law", "feedforward") != "feedforward":
        return amax
    from pinstt.certify.psi import make_psi

    ratio = np.atleast_1d(np.asarray(case.system.get("mass_ratio", 1.0), dtype=float))
    m_hi = max(1.0, float(np.max(ratio)))
    w_bar = flat_limit(case.system.get("disturbance_bound", 0.0), spec.layout,
                       "system.disturbance_bound", case)
    keep = 1.0 - float(case.tube["rate_margin"])
    margin = make_psi(case.controller.get("psi")).at_one * amax / m_hi - w_bar
    cap = share * keep * margin
    return np.where(cap > 0, np.minimum(amax, cap), amax)


def workspace_box(spec: ir.Spec, case: CaseConfig, x0: np.ndarray,
                  vmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Box of the flat signal for the big-M constants: x0 and every region's bounding box,
    padded by a tenth of the extent, within reach of x0 and within system.workspace if given."""
    layout = spec.layout
    lo, hi = x0.copy(), x0.copy()
    agents = layout.agents or (None,)

    def grow(shape: ir.Shape) -> None:
        for comp, a, b in shape_extent(shape):
            for agent in agents:
                idx = layout.agent_slice(agent).start + comp
                lo[idx], hi[idx] = min(lo[idx], a), max(hi[idx], b)

    for p in ir.predicates(spec.formula):
        if isinstance(p, ir.InRegion):
            grow(p.region)
    pad = 0.1 * np.maximum(hi - lo, 1e-3) + 0.1 * np.max(hi - lo)
    lo, hi = lo - pad, hi + pad
    reach = vmax * spec.horizon
    lo, hi = np.maximum(lo, x0 - reach), np.minimum(hi, x0 + reach)
    declared = case.system.get("workspace")
    if declared and len(declared) in (layout.agent_dim, layout.dim):
        bounds = np.asarray(declared, dtype=float)
        if len(bounds) == layout.agent_dim:
            bounds = np.tile(bounds, (layout.n_agents, 1))
        lo, hi = np.maximum(lo, bounds[:, 0]), np.minimum(hi, bounds[:, 1])
    return lo, np.maximum(hi, lo)


def default_floor(spec: ir.Spec) -> float:
    """A quarter of the smallest region size (radius or half-width) or bearing half-width."""
    sizes = []
    for p in ir.predicates(spec.formula):
        if isinstance(p, (ir.InRegion, ir.Relative)):
            sizes.append(shape_size(p.region))
        elif isinstance(p, ir.Bearing):
            sizes.append((p.hi - p.lo) / 2)
    size = min((s for s in sizes if math.isfinite(s)), default=0.4)
    return 0.25 * size


def check_step(spec: ir.Spec) -> float:
    """Sampling step for the robustness check: divides every interval bound and the horizon,
    at most min(0.05, horizon / 1000) seconds."""
    values = [v for v in ir.interval_bounds(spec.formula) | {spec.horizon} if v > 0]
    fracs = [Fraction(v).limit_denominator(10**6) for v in values]
    den = math.lcm(*(f.denominator for f in fracs))
    g = Fraction(math.gcd(*(int(f * den) for f in fracs)), den)
    target = min(0.05, spec.horizon / 1000)
    return float(g) / math.ceil(float(g) / target)
