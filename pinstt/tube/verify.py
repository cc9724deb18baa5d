"""The continuous-time certificate of a tube (DESIGN.md §6; paper Sec. 3.2 goes further).

Checks, each with what was required, what was proven, the margin and where it is worst:

1. ``speed`` ||dc/dt|| <= L_c and ``radius_rate`` |dr/dt| <= L_r on all of [0, t_f], and
2. ``radius_min`` r >= r_d — interval bound propagation with bisection (:mod:`bounds`);
3. ``stl``: on the grid of spacing D (dividing every interval bound) every ball is inflated to
   ``r(t_k) + (L_c + L_r) D / 2`` (so it holds the whole tube over its cell) and the sound
   interval robustness, with closed until-windows for the lower end, must exceed the float
   tolerance (which also covers the float32 rounding of the deployed ONNX model);
4. ``start``: x0 inside the tube at t = 0, and |e_v(0)| < p_v for the declared initial velocity;
5. ``feas1`` / ``feas2``: the controller's feasibility conditions for the declared limits.

The paper's own condition (Theorem 3.3, eta_hat + L eps <= 0) is reported beside these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinstt.config import CaseConfig, per_axis
from pinstt.stl import ir
from pinstt.stl.printer import format_formula
from pinstt.stl.semantics import Bounds, check_length
from pinstt.stl.tube_bounds import tube_robustness_signal
from pinstt.tube.bounds import evaluate, net_params, prove
from pinstt.tube.collocation import check_grid_spacing
from pinstt.tube.network import TubeNet
from pinstt.tube.train import initial_state, theorem_lipschitz


@dataclass
class CheckResult:
    """One line of the certificate."""

    name: str
    description: str
    passed: bool
    required: float
    proven: float
    margin: float
    worst: dict[str, Any] = field(default_factory=dict)
    detail: dict[str, Any] = field(default_factory=dict)

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "passed": self.passed,
                "required": _finite(self.required), "proven": _finite(self.proven),
                "margin": _finite(self.margin), "worst": self.worst, "detail": self.detail}


@dataclass
class Verification:
    """All checks, the paper's condition, and per-cell data for the log."""

    checks: list[CheckResult]
    paper_condition: dict[str, Any]
    tolerance: float
    grid_spacing: float
    inflation: float
    cells: dict[str, dict[str, np.ndarray]]
    robustness_lo: np.ndarray
    grid: np.ndarray

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def failed(self) -> list[CheckResult]:
        return [c for c in self.checks if not c.passed]


def _finite(x: float) -> float | str:
    return float(x) if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def _proof_check(name: str, description: str, result: Any, lower: bool) -> CheckResult:
    worst = {"cell": [float(result.worst_cell[0]), float(result.worst_cell[1])],
             "observed": float(result.observed)}
    if result.counterexample_t is not None:
        worst["counterexample_t"] = float(result.counterexample_t)
    return CheckResult(name, description, bool(result.passed), float(result.required),
                       float(result.proven), float(result.margin), worst,
                       {"status": result.status, "cells": int(result.cells),
                        "bound": "lower" if lower else "upper"})


def verify_tube(net: TubeNet, spec: ir.Spec, case: CaseConfig, *,
                max_cells: int = 200_000) -> Verification:
    """Run every check of the certificate for ``net`` against ``spec`` and ``case``."""
    from pinstt.tube.sanity import check_network
    check_network(net, spec, f"tube checked against {case.path}")  # shape, horizon, finite weights: before any proof
    tube = case.tube
    l_c, l_r, r_d = float(tube["L_c"]), float(tube["L_r"]), float(tube["r_min"])
    tol = float(tube["float_tolerance"])
    t_f = spec.horizon
    params = net_params(net)
    checks: list[CheckResult] = []
    cells: dict[str, dict[str, np.ndarray]] = {}
    for name, limit, desc, lower in (
            ("speed", l_c, f"||dc/dt|| <= L_c = {l_c:g} for all t in [0, {t_f:g}]", False),
            ("radius_rate", l_r, f"|dr/dt| <= L_r = {l_r:g} for all t in [0, {t_f:g}]", False),
            ("radius_min", r_d, f"r(t) >= r_d = {r_d:g} for all t in [0, {t_f:g}]", True)):
        result = prove(params, name, limit, t_f, max_cells=max_cells)
        checks.append(_proof_check(name, desc, result, lower))
        cells[name] = {"t_lo": result.cell_lo, "t_hi": result.cell_hi, "bound": result.cell_bound}

    spacing = float(tube["grid_spacing"])
    n_steps = check_grid_spacing(spec, spacing, str(case.path))
    grid = np.arange(n_steps + 1) * spacing
    check_length(spec.formula, grid.size, spacing)  # a formula longer than the horizon: refuse
    c, r, dc, dr = evaluate(params, grid)
    inflation = (l_c + l_r) * spacing / 2
    agents, block = spec.layout.n_agents, spec.layout.agent_dim
    rad = np.repeat((r + inflation + tol)[:, None], agents, axis=1)  # one ball per agent
    signal = tube_robustness_signal(spec.formula, spec.layout, c, rad, spacing, closed_until=True)
    lo0, hi0 = float(signal.lo[0]), float(signal.hi[0])
    parts = spec.formula.args if isinstance(spec.formula, ir.And) else (spec.formula,)
    regions = dict(spec.regions)
    conjuncts = []
    for part in parts:
        b: Bounds = tube_robustness_signal(part, spec.layout, c, rad, spacing, closed_until=True)
        conjuncts.append({"formula": format_formula(part, spec.layout, regions),
                          "lower_bound": float(b.lo[0]), "passed": bool(b.lo[0] > tol)})
    checks.append(CheckResult(
        "stl", "lower bound of the robustness of every signal in the continuous tube > tolerance "
               f"(grid D = {spacing:g} s, balls inflated by (L_c + L_r) D / 2 = {inflation:.4g} m "
               f"plus the tolerance {tol:g})",
        lo0 > tol, tol, lo0, lo0 - tol,
        {"upper_bound": hi0, "weakest_conjunct": min(conjuncts, key=lambda d: d["lower_bound"])},
        {"conjuncts": conjuncts}))

    x0 = initial_state(spec, case)
    dist0 = float(np.max(np.linalg.norm((x0 - c[0]).reshape(agents, block), axis=-1)))
    checks.append(CheckResult(
        "start", "x0 inside the tube at t = 0: ||x0 - c(0)|| < r(0) - tolerance (every agent)",
        dist0 < float(r[0]) - tol,
        float(r[0]) - tol, dist0, float(r[0]) - tol - dist0, {"t": 0.0},
        {"x0": x0.tolist(), "c0": c[0].tolist(), "r0": float(r[0])}))
    checks.extend(_controller_checks(case, spec, x0, c[0], float(r[0]), l_c, l_r))

    from pinstt.tube.falsify import falsify

    fals = falsify(net, spec, grid_spacing=spacing, l_c=l_c, l_r=l_r, r_min=r_d)
    # margin: the smallest slack of the four things searched (negative where one is violated)
    slack = min(fals.min_robustness, l_c - fals.max_speed, l_r - fals.max_radius_rate,
                fals.min_radius - r_d)
    checks.append(CheckResult(
        "falsification", "independent search (dense random in-tube signals, random times) finds "
                         "no violation", not fals.violations, 0.0, slack, slack, {},
        fals.as_json()))
    paper = _paper_condition(spec, case, float(np.max(r)), spacing)
    return Verification(checks, paper, tol, spacing, inflation, cells, np.asarray(signal.lo), grid)


def _controller_checks(case: CaseConfig, spec: ir.Spec, x0: np.ndarray, c0: np.ndarray, r0: float,
                       l_c: float, l_r: float) -> list[CheckResult]:
    """Initial velocity error inside the funnel, feas1 and feas2 (double integrator models)."""
    from pinstt.control.feasibility import check_input, check_velocity
    from pinstt.control.psi import make_psi

    system, ctrl, path = case.system, case.controller, case.path
    if system["model"] == "franka":
        return [CheckResult("feasibility", "feas1/feas2 (eqn:feas1, eqn:feas2)", True, 0.0, 0.0,
                            0.0, {}, {"applicable": False, "reason":
                                      "joint-space limits of the arm are checked in simulation"})]
    n = spec.layout.dim
    taubar = per_axis(system["acceleration_limit"], n, "system.acceleration_limit", path)
    # Stage I's vbar: controller.velocity_limit when given (it may be below the robot's limit)
    v_stage1 = np.asarray(per_axis(ctrl.get("velocity_limit", system["velocity_limit"]), n,
                                   "controller.velocity_limit", path))
    wbar = per_axis(system.get("disturbance_bound", 0.0), n, "system.disturbance_bound", path)
    p_v = per_axis(ctrl["p_v"], n, "controller.p_v", path)
    psi = make_psi(ctrl.get("psi"))
    v0 = np.asarray(system.get("initial_velocity", [0.0] * n), dtype=float)
    e = x0 - c0
    dist = float(np.linalg.norm(e))
    v_r = np.zeros(n) if dist == 0 else -(e / dist) * float(psi(np.array(dist / r0))) * v_stage1
    ev = np.abs(v0 - v_r)
    margin_ev = float(np.min(np.asarray(p_v) - ev))
    out = [CheckResult("initial_velocity", "|e_v(0)| = |v(0) - v_r(0)| < p_v per axis",
                       margin_ev > 0, float(min(p_v)), float(np.max(ev)), margin_ev, {"t": 0.0},
                       {"e_v0": ev.tolist(), "p_v": p_v})]
    # strict forms: ||p_v|| over every axis of the per-axis funnel, and the bounds scaled by
    # Psi(1), the fraction of vbar / taubar the controller reaches at an error's limit
    # each agent tracks its own ball, so its own axes' funnel widths count (||c_i'|| <= ||c'||)
    blocks = np.asarray(p_v).reshape(spec.layout.n_agents, spec.layout.agent_dim)
    widest = blocks[int(np.argmax(np.linalg.norm(blocks, axis=1)))]
    f1 = check_velocity(min(v_stage1), l_c, l_r, widest, psi=psi)
    out.append(CheckResult("feas1", "Psi(1) vbar >= L_c + L_r + ||p_v|| (eqn:feas1, p_v per axis "
                                    "of one agent)",
                           f1.passed, f1.detail["required"], f1.detail["available"], f1.margin, {},
                           f1.detail))
    f2 = check_input(taubar, p_v=p_v, q_v=ctrl["q_v"], mu_v=ctrl["mu_v"],
                     a_r_bar=ctrl["a_r_bar"], w_bar=wbar, psi=psi)
    out.append(CheckResult("feas2", "Psi(1) taubar >= max|V_M| + wbar + mu_v (p_v - q_v) + abar_r "
                                    "(eqn:feas2, double integrator: m = 1, V_M = 0)",
                           f2.passed, float(max(f2.detail["required"])),
                           float(min(f2.detail["available"])), f2.margin, {}, f2.detail))
    return out


def _paper_condition(spec: ir.Spec, case: CaseConfig, r_bar: float, spacing: float) -> dict[str, Any]:
    """Theorem 3.3: eta_hat + L eps <= 0 with the sampled mode's covering radius (reported only)."""
    from pinstt.tube.collocation import make_collocation

    coll = make_collocation(spec, case.tube, str(case.path))
    lip = theorem_lipschitz(spec, case, coll.eps, r_bar)
    eta_hat = -lip * coll.eps if case.tube["robustness"] == "sampled" else 0.0
    value = eta_hat + lip * coll.eps
    return {"theorem": "th:constr", "condition": "eta_hat + L * eps <= 0", "eta_hat": eta_hat,
            "L": lip, "eps": coll.eps, "value": value, "holds": bool(value <= 1e-12),
            "note": "informational: pinstt certifies with the interval checks above, which do not "
                    "rely on sampling the ball"}
