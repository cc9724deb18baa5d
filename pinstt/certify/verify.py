"""The continuous-time certificate of a tube (paper Sec. 3.2 goes further).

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
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pinstt.case.config import CaseConfig, per_axis
from pinstt.certify.bounds import evaluate, net_params, prove
from pinstt.certify.checks import CheckResult
from pinstt.certify.collocation import check_grid_spacing
from pinstt.certify.params import Network
from pinstt.certify.task import initial_state, theorem_lipschitz
from pinstt.stl import ir
from pinstt.stl.printer import format_formula
from pinstt.stl.semantics import Bounds, check_length
from pinstt.stl.tube_bounds import tube_robustness_signal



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

    tracking: dict[str, Any] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        """The tube is certified (what a verified.onnx needs)."""
        return all(c.passed for c in self.checks if c.part == "tube")

    @property
    def tracking_proven(self) -> bool:
        """The closed loop provably stays in the tube under the declared model class."""
        part = [c for c in self.checks if c.part == "tracking"]
        return bool(part) and all(c.passed for c in part)

    def failed(self, part: str = "tube") -> list[CheckResult]:
        """The failed checks of one part."""
        return [c for c in self.checks if c.part == part and not c.passed]


def _proof_check(name: str, description: str, result: Any, lower: bool) -> CheckResult:
    worst = {"cell": [float(result.worst_cell[0]), float(result.worst_cell[1])],
             "observed": float(result.observed)}
    if result.counterexample_t is not None:
        worst["counterexample_t"] = float(result.counterexample_t)
    return CheckResult(name, description, bool(result.passed), float(result.required),
                       float(result.proven), float(result.margin), worst,
                       {"status": result.status, "cells": int(result.cells),
                        "bound": "lower" if lower else "upper"})


def verify_tube(net: Network, spec: ir.Spec, case: CaseConfig, *,
                max_cells: int = 200_000, tracking: bool = True,
                cross_checks: bool = True) -> Verification:
    """Run every check of the certificate for ``net`` against ``spec`` and ``case``; with
    ``tracking=False`` the tube part only (what ``pinstt train`` checks first, before the
    tracking part with :func:`verify_tracking`). ``cross_checks=False`` leaves out the
    falsification search and the paper's condition (train's own run: neither is a proof, and a
    search in a tube whose sound checks pass finds nothing they did not bound)."""
    from pinstt.certify.sanity import check_network
    check_network(net, spec, f"tube checked against {case.path}")  # shape, horizon, finite weights: before any proof
    tube = case.tube
    l_c, l_r, r_d = float(tube["L_c"]), float(tube["L_r"]), float(tube["r_min"])
    t_f = spec.horizon
    params = net_params(net)
    checks: list[CheckResult] = []
    tol, f32 = _float32_tolerance(params, float(tube["float_tolerance"]), t_f,
                                  float(tube["grid_spacing"]))
    f32_errors = (f32.detail["cover"], f32.detail["rates"])
    cells: dict[str, dict[str, np.ndarray]] = {}
    for name, limit, desc, lower in (
            ("speed", l_c, f"||dc/dt|| <= L_c = {l_c:g} for all t in [0, {t_f:g}]"
                           + (" (each agent's own centre)" if spec.layout.n_agents > 1 else ""),
             False),
            ("radius_rate", l_r, f"|dr/dt| <= L_r = {l_r:g} for all t in [0, {t_f:g}]", False),
            ("radius_min", r_d, f"r(t) >= r_d = {r_d:g} for all t in [0, {t_f:g}]", True)):
        result = prove(params, name, limit, t_f, max_cells=max_cells,
                       groups=spec.layout.n_agents)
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
    checks.append(f32)
    tracking_part: list[CheckResult] = []
    tracking_summary: dict[str, Any] = {}
    if tracking:
        tracking_part, tracking_summary = _tracking(case, spec, params, x0, c[0], float(r[0]),
                                                    dc[0], float(dr[0]), l_c, l_r, f32_errors)

    if not cross_checks:
        return Verification(checks + tracking_part, {}, tol, spacing, inflation, cells,
                            np.asarray(signal.lo), grid, tracking_summary)
    from pinstt.certify.falsify import falsify

    fals = falsify(net, spec, grid_spacing=spacing, l_c=l_c, l_r=l_r, r_min=r_d)
    # margin: the smallest slack of the four things searched (negative where one is violated)
    slack = min(fals.min_robustness, l_c - fals.max_speed, l_r - fals.max_radius_rate,
                fals.min_radius - r_d)
    checks.append(CheckResult(
        "falsification", "independent search (dense random in-tube signals, random times) finds "
                         "no violation", not fals.violations, 0.0, slack, slack, {},
        fals.as_json()))
    paper = _paper_condition(spec, case, float(np.max(r)), spacing)
    return Verification(checks + tracking_part, paper, tol, spacing, inflation, cells,
                        np.asarray(signal.lo), grid, tracking_summary)


def verify_tracking(net: Network, spec: ir.Spec, case: CaseConfig,
                    tube_part: Verification) -> Verification:
    """Add the tracking part to a tube-part-only :class:`Verification` of the same ``net``
    (``verify_tube(..., tracking=False)``): the same checks ``verify_tube`` makes, on the float32
    errors that the tube part proved."""
    params = net_params(net)
    f32 = next(c for c in tube_part.checks if c.name == "float32")
    c, r, dc, dr = evaluate(params, tube_part.grid)  # as verify_tube evaluates it, to the bit
    l_c, l_r = float(case.tube["L_c"]), float(case.tube["L_r"])
    checks, summary = _tracking(case, spec, params, initial_state(spec, case), c[0], float(r[0]),
                                dc[0], float(dr[0]), l_c, l_r,
                                (f32.detail["cover"], f32.detail["rates"]))
    tube_checks = [ch for ch in tube_part.checks if ch.part == "tube"]
    return replace(tube_part, checks=tube_checks + checks, tracking=summary)


def used_tolerance(declared: float, bound: float) -> float:
    """The tolerance of the checks: the declared one, or 1.05 times the proven float32 bound
    (three digits) when that is larger; inf for a bound that is not finite."""
    return max(declared, float(f"{bound * 1.05:.2e}")) if math.isfinite(bound) else math.inf


def _float32_tolerance(params: Any, declared: float, horizon: float,
                       spacing: float) -> tuple[float, CheckResult]:
    """The tolerance every check uses: the declared one, raised to the proven float32 error
    bound of the deployed ONNX model (pinstt.certify.float32) when that is larger, so the
    certificate covers the model the robot runs without a number the user has to guess."""
    from pinstt.certify.float32 import float32_cells
    from pinstt.certify.kernels import measured_bound

    bound, kernels = measured_bound(params, float32_cells(horizon, spacing))
    worst = bound.worst
    used = used_tolerance(declared, worst)
    return used, CheckResult(
        "float32", "the float32 ONNX model's error (||c32 - c|| + |r32 - r| and the rates) is "
                   "within the tolerance every other check uses (the declared "
                   "tube.float_tolerance, raised to the proven bound when that is larger)",
        math.isfinite(worst) and worst <= used, used, worst, used - worst,
        {"where": bound.where()}, {"declared": declared, "used": used,
                                   "cover": float(np.max(bound.cover)),
                                   "rates": float(np.max(bound.rates)),
                                   "kernel_accuracy": kernels})


def _tracking(case: CaseConfig, spec: ir.Spec, params: Any, x0: np.ndarray, c0: np.ndarray,
              r0: float, dc0: np.ndarray, dr0: float, l_c: float, l_r: float,
              f32_errors: tuple[float, float]) -> tuple[list[CheckResult], dict[str, Any]]:
    """The tracking part: the robot's own proof where it declares one (an arm's), else the
    point-mass proof of pinstt.certify.tracking."""
    from pinstt.certify.tracking import tracking_checks, tracking_setup
    from pinstt.case.robots import load, robot

    proof = robot(case.system["model"]).proof
    if proof is not None:
        return load(proof)(case, params, x0, c0, r0, f32_errors)
    # the deployed model's proven errors on (c, r) and on their rates enter v_r's error
    setup = replace(tracking_setup(case, spec), tolerance=f32_errors[0],
                    rate_tolerance=f32_errors[1])
    v0 = np.asarray(case.system.get("initial_velocity", [0.0] * spec.layout.dim), dtype=float)
    v0 = np.broadcast_to(v0.ravel(), (spec.layout.dim,)) if v0.size in (1, spec.layout.dim) \
        else v0.ravel()
    checks, summary = tracking_checks(params, setup, spec.horizon, x0, v0, c0, r0, dc0, dr0,
                                      l_c, l_r)
    summary["proven"] = all(c.passed for c in checks)
    return checks, summary


def _paper_condition(spec: ir.Spec, case: CaseConfig, r_bar: float, spacing: float) -> dict[str, Any]:
    """Theorem 3.3: eta_hat + L eps <= 0 with the sampled mode's covering radius (reported only)."""
    from pinstt.certify.collocation import make_collocation

    coll = make_collocation(spec, case.tube, str(case.path))
    lip = theorem_lipschitz(spec, case, coll.eps, r_bar)
    eta_hat = -lip * coll.eps if case.tube["robustness"] == "sampled" else 0.0
    value = eta_hat + lip * coll.eps
    return {"theorem": "th:constr", "condition": "eta_hat + L * eps <= 0", "eta_hat": eta_hat,
            "L": lip, "eps": coll.eps, "value": value, "holds": bool(value <= 1e-12),
            "note": "informational: pinstt certifies with the interval checks above, which do not "
                    "rely on sampling the ball"}
