"""The tracking part of the certificate: the closed loop stays in the tube (docs/tracking-proof.md).

Everything here rests on what pinstt proves of the tube (interval bounds of c, c', c'', r, r',
r'' over time cells, :mod:`pinstt.certify.curvature`), on the constants of Psi, and on the declared
model class ``x' = v, v' = u / m + w`` per axis with ``m`` in ``[m_lo, m_hi]`` (mass ratio) and
``|w_i| <= wbar_i``. No number a user merely asserts enters a check: the bound abar_r on
``|dv_r/dt|`` that the paper's feas2 needs is *derived* per time cell.

Two Stage I laws (``controller.law``):

* ``feedforward`` (default): ``v_r = c' + (r' - beta(t)) (x - c) / r`` per agent, with
  ``beta(t) = kappa ||gamma_v(t)||`` over the agent's axes, kappa > 1. With ``z = (x - c)/r``,
  ``z' = (-beta z + e_v) / r``, so ``||z||`` never exceeds ``zeta = max(||z(0)||, 1/kappa) < 1``.
* ``paper``: ``v_r = -(x - c)/||x - c|| Psi(||x - c|| / r) vbar`` (eqn:bdvelcon_ball).

Stage II is the paper's funnel law for both, run with a zero-order hold at step dt; the
sampled-data check bounds what e_v can do between two samples (three conditions per axis and
cell: feas2, the drift while the input is weaker than needed, a full push within one step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.certify.bounds import NetParams
from pinstt.certify.checks import CheckResult
from pinstt.certify.curvature import curvature_bounds
from pinstt.certify.psi import Psi, PsiConstants
from pinstt.intervals.roundoff import EPS

LAWS = ("feedforward", "paper")
#: ``controller.agent_radius`` values the proof models (pinstt.control.controller reads the same)
AGENT_RADII = ("shared", "joint_inner")
#: most time cells the proof evaluates (each cell is a whole number of control steps)
MAX_CELLS = 40_000
#: cells of the first, coarse pass (:func:`tracking_checks`). A bound over a cell holds on each
#: of its control steps, so a coarse pass that proves every check is a proof; only when one
#: fails is the proof redone on MAX_CELLS cells (a long horizon proves in a fraction of the
#: time, its margins a little smaller: docs/benchmarks.md)
COARSE_CELLS = 8_000
#: checks that read no cell bound (the finer pass cannot change them)
CELL_FREE_CHECKS = frozenset({"stage1_invariance"})


@dataclass(frozen=True)
class TrackingSetup:
    """The controller and the declared model class, all (m,) per axis unless said.

    law: one of LAWS. psi, consts: Psi and its proven constants. vbar: Stage I speed (paper law).
    kappa: feedforward gain over the funnel width (> 1). velocity_limit, taubar: the robot's
    limits. p_v, q_v, mu_v: the funnel. w_bar: disturbance bound. mass_ratio: (m_lo, m_hi).
    dt: control step (s). tolerance: deployed-model error ||c32 - c|| + |r32 - r|
    (and on c', r' unless rate_tolerance is given). agents, block: K, d.
    """

    law: str
    psi: Psi
    consts: PsiConstants
    vbar: float
    kappa: float
    velocity_limit: np.ndarray
    taubar: np.ndarray
    p_v: np.ndarray
    q_v: np.ndarray
    mu_v: np.ndarray
    w_bar: np.ndarray
    mass_ratio: tuple[float, float]
    dt: float
    tolerance: float
    agents: int
    block: int
    declared_a_r_bar: np.ndarray | None = None
    #: bound of the deployed model's error on c', r' (default: ``tolerance``, which then bounds
    #: ||c32 - c|| + |r32 - r| as well)
    rate_tolerance: float | None = None
    #: how each agent reads the tube radius (``controller.agent_radius``): ``shared`` steers it
    #: into r, ``joint_inner`` into r / sqrt(K); every bound below uses that agent radius
    agent_radius: str = "shared"

    def __post_init__(self) -> None:
        """Refuse the sign assumptions every bound below makes (a clear error, not a false
        proof): positive limits, step and funnel, 0 < q_v <= p_v, mu_v >= 0, wbar >= 0."""
        from pinstt.errors import ConfigError

        positive = {"system.velocity_limit": self.velocity_limit,
                    "system.acceleration_limit": self.taubar, "controller.p_v": self.p_v,
                    "controller.q_v": self.q_v, "simulation.dt": self.dt}
        if self.law == "paper":
            positive["controller.velocity_limit"] = self.vbar
        for key, value in positive.items():
            if not np.all(np.asarray(value, dtype=float) > 0):
                raise ConfigError(f"key '{key}' must be > 0 for the tracking proof, got "
                                  f"{np.asarray(value).tolist()}")
        for key, value in {"controller.mu_v": self.mu_v,
                           "system.disturbance_bound": self.w_bar,
                           "tube.float_tolerance": self.tolerance,
                           "rate tolerance": 0.0 if self.rate_tolerance is None
                           else self.rate_tolerance}.items():
            if not np.all(np.asarray(value, dtype=float) >= 0):
                raise ConfigError(f"key '{key}' must be >= 0 for the tracking proof, got "
                                  f"{np.asarray(value).tolist()}")
        if np.any(self.q_v > self.p_v):
            raise ConfigError(f"key 'controller.q_v' must be <= controller.p_v per axis, got "
                              f"q_v={self.q_v.tolist()}, p_v={self.p_v.tolist()}")
        if not (0 < self.mass_ratio[0] <= self.mass_ratio[1]):
            raise ConfigError(f"key 'system.mass_ratio' must be 0 < lo <= hi, got "
                              f"{list(self.mass_ratio)}")
        if self.agent_radius not in AGENT_RADII:
            raise ConfigError(f"key 'controller.agent_radius' must be one of {AGENT_RADII}, got "
                              f"{self.agent_radius!r}")
        if not self.psi.at_one > 0:
            raise ConfigError(f"Psi(1) = {self.psi.at_one} must be > 0")

    @property
    def radius_scale(self) -> float:
        """The agent radius over the tube radius: 1, or 1 / sqrt(K) for joint_inner."""
        return 1.0 / math.sqrt(self.agents) if self.agent_radius == "joint_inner" \
            and self.agents > 1 else 1.0


@dataclass(frozen=True)
class CellBounds:
    """Per-cell (K,) or (K, m) worst cases that every check below reads."""

    t_lo: np.ndarray
    t_hi: np.ndarray
    r_lo: np.ndarray
    abs_dr: np.ndarray
    abs_d2r: np.ndarray
    abs_dc: np.ndarray
    abs_d2c: np.ndarray
    gamma_hi: np.ndarray
    gamma_lo: np.ndarray
    gamma_rate: np.ndarray


def _cells(horizon: float, dt: float, max_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell ends: whole multiples of dt (each control step lies inside one cell)."""
    steps = max(1, int(math.ceil(horizon / dt - 1e-9)))
    group = max(1, int(math.ceil(steps / max_cells)))
    edges = np.minimum(np.arange(0, steps + group, group) * dt, horizon)
    edges = np.unique(np.append(edges, horizon))
    return edges[:-1], edges[1:]


def cell_bounds(params: NetParams, setup: TrackingSetup, horizon: float,
                max_cells: int = MAX_CELLS) -> CellBounds:
    """Bound the tube and the funnel on every cell of [0, horizon]; r and its rates are the
    agent radius rho = s r each agent is steered into (s = ``setup.radius_scale``)."""
    lo, hi = _cells(horizon, setup.dt, max_cells)
    cb = curvature_bounds(params, lo, hi)
    s = setup.radius_scale
    spread = setup.p_v - setup.q_v
    gamma_hi = spread * np.exp(-setup.mu_v * lo[:, None]) + setup.q_v
    gamma_lo = spread * np.exp(-setup.mu_v * hi[:, None]) + setup.q_v
    rate = setup.mu_v * spread * np.exp(-setup.mu_v * lo[:, None])
    down, up = s * (1.0 - 4 * EPS), s * (1.0 + 4 * EPS)  # the product's round-off, outward
    return CellBounds(lo, hi, down * cb.r_lo, up * cb.abs_dr, up * cb.abs_d2r, cb.abs_dc,
                      cb.abs_d2c, gamma_hi, gamma_lo, rate)


def _agent_norm(a: np.ndarray, setup: TrackingSetup) -> np.ndarray:
    """(K, m) -> (K, agents): the norm over each agent's axes."""
    return np.linalg.norm(a.reshape(a.shape[0], setup.agents, setup.block), axis=2)


def _to_axes(a: np.ndarray, setup: TrackingSetup) -> np.ndarray:
    """(K, agents) -> (K, m): each agent's value on each of its axes."""
    return np.repeat(a, setup.block, axis=1)


def reference_rate_bound(b: CellBounds, setup: TrackingSetup, zeta: float) -> dict[str, np.ndarray]:
    """Proven sup |dv_r,i/dt| per cell and axis (K, m), the velocity bound and the error of v_r.

    feedforward: ``|c_i''| + (|r''| + |beta'|) zeta + (|r'| + beta)(beta zeta + gamma_i) / r``;
    paper: ``vbar M (vbar + ||gamma|| + ||c'|| + |r'|) / r`` with ``M = max(sup Psi', sup Psi/e)``.
    """
    r = b.r_lo[:, None]
    dr = b.abs_dr[:, None]
    tol = setup.tolerance  # ||dc|| + |dr| of the deployed model's centre and radius
    rate_tol = tol if setup.rate_tolerance is None else setup.rate_tolerance
    if setup.law == "feedforward":
        beta = _to_axes(setup.kappa * _agent_norm(b.gamma_hi, setup), setup)
        beta_rate = _to_axes(setup.kappa * _agent_norm(b.gamma_rate, setup), setup)
        a_r = (b.abs_d2c + (b.abs_d2r[:, None] + beta_rate) * zeta
               + (dr + beta) * (beta * zeta + b.gamma_hi) / r)
        velocity = b.abs_dc + (dr + beta) * zeta + b.gamma_hi
        # |dv_r| <= |d c'| + zeta |d r'| + (|r'| + beta)(||d c|| + zeta |d r|) / r
        v_err = rate_tol * (1.0 + zeta) + (dr + beta) * tol / r
        return {"a_r": a_r, "velocity": velocity, "v_r_error": v_err, "beta": beta}
    m = setup.consts.map_lipschitz
    rel = (setup.vbar + _agent_norm(b.gamma_hi, setup) + _agent_norm(b.abs_dc, setup))
    a_r = _to_axes(setup.vbar * m * (rel + b.abs_dr[:, None]) / b.r_lo[:, None], setup)
    velocity = _to_axes(setup.psi.at_one * setup.vbar + _agent_norm(b.gamma_hi, setup), setup)
    v_err = np.broadcast_to(tol * setup.vbar * m / r, a_r.shape)  # ||J|| ||dc|| + |dv_r/dr| |dr|
    return {"a_r": a_r, "velocity": velocity, "v_r_error": v_err}


def _worst(values: np.ndarray, b: CellBounds) -> dict[str, Any]:
    """Where the smallest margin sits: cell and axis."""
    k, i = np.unravel_index(int(np.argmin(values)), values.shape) if values.ndim == 2 else (
        int(np.argmin(values)), 0)
    return {"t_lo": float(b.t_lo[k]), "t_hi": float(b.t_hi[k]), "axis": int(i)}


def _nan_min(a: np.ndarray) -> float:
    """The minimum, with any NaN counting as -inf (a NaN margin never passes)."""
    a = np.asarray(a, dtype=float)
    return -math.inf if a.size == 0 or np.any(np.isnan(a)) else float(np.min(a))


def tracking_checks(params: NetParams, setup: TrackingSetup, horizon: float, x0: np.ndarray,
                    v0: np.ndarray, c0: np.ndarray, r0: float, dc0: np.ndarray, dr0: float,
                    l_c: float, l_r: float) -> tuple[list[CheckResult], dict[str, Any]]:
    """The tracking checks and a summary (proven abar_r per axis, law, zeta): first on at most
    COARSE_CELLS cells; if a check fails there, again on MAX_CELLS (the finer bounds decide)."""
    args = (params, setup, horizon, x0, v0, c0, r0, dc0, dr0, l_c, l_r)
    checks, summary = _checks_on_cells(*args, max_cells=COARSE_CELLS)
    if summary["cells"] >= _cell_count(horizon, setup.dt, MAX_CELLS):
        return checks, summary  # already the finest cells
    # a failure the cells cannot change (stage1_invariance) is not worth the finer pass; a
    # declared abar_r is judged against the finest proven bound, like every check
    short = [ch for ch in checks if not ch.passed and ch.name not in CELL_FREE_CHECKS]
    if short or summary.get("a_r_bar_declared_holds") is False:
        return _checks_on_cells(*args, max_cells=MAX_CELLS)
    return checks, summary


def _cell_count(horizon: float, dt: float, max_cells: int) -> int:
    """How many cells :func:`_cells` makes."""
    return int(_cells(horizon, dt, max_cells)[0].size)


def _checks_on_cells(params: NetParams, setup: TrackingSetup, horizon: float, x0: np.ndarray,
                     v0: np.ndarray, c0: np.ndarray, r0: float, dc0: np.ndarray, dr0: float,
                     l_c: float, l_r: float, *, max_cells: int
                     ) -> tuple[list[CheckResult], dict[str, Any]]:
    """The tracking checks on at most ``max_cells`` cells of whole control steps."""
    b = cell_bounds(params, setup, horizon, max_cells)
    part = "tracking"
    scale = setup.radius_scale
    rho0, drho0 = scale * r0, scale * dr0  # the agent radius each agent is steered into
    z0 = _agent_norm(((x0 - c0) / rho0)[None, :], setup)[0]
    if setup.law == "feedforward":
        z_max = max(float(np.max(z0)), 1.0 / setup.kappa)
        zeta = z_max
    else:  # the paper law's invariant is e_x < 1; its bounds need no zeta
        z_max = max(float(np.max(z0)), _round_down(1.0 - setup.tolerance / rho0))
        zeta = 1.0
    bound = reference_rate_bound(b, setup, zeta)
    a_r, v_err = bound["a_r"], bound["v_r_error"]
    checks: list[CheckResult] = []

    # every bound divides by the agent radius: it must be proven positive on every cell
    checks.append(CheckResult(
        "radius_positive", "the proven lower bound of the agent radius rho = "
                           f"{'r / sqrt(K)' if scale < 1 else 'r'} is > 0 on every cell (every "
                           "bound below divides by it)",
        _nan_min(b.r_lo) > 0, 0.0, _nan_min(b.r_lo), _nan_min(b.r_lo), _worst(b.r_lo, b),
        {"agent_radius": setup.agent_radius, "radius_scale": scale}, part))

    # the start set: every x(0), v(0) with ||z(0)|| <= z_max, |e_v(0)| <= e_max (e_v(0) with
    # this law's v_r(0) at x(0)); e_max leaves the error of v_r inside the funnel's start p_v
    e_max = np.nextafter(setup.p_v - v_err[0], -np.inf)
    v_r0 = _reference_at_start(setup, x0, c0, dc0, rho0, drho0)
    ev0 = np.abs(v0 - v_r0)
    m0 = np.minimum(e_max - ev0, e_max)
    start_set = _start_set(setup, z_max, e_max, c0, dc0, rho0, drho0, z0, ev0, v_r0)
    checks.append(CheckResult(
        "initial_velocity", "the start set |e_v(0)| <= e_max = p_v less the error of v_r lies in "
                            "the funnel (e_max > 0) and holds the declared start: "
                            "|v(0) - v_r(0)| <= e_max per axis",
        _nan_min(m0) >= 0 and _nan_min(e_max) > 0, float(np.min(e_max)), float(np.max(ev0)),
        _nan_min(m0), {"t": 0.0},
        {"e_v0": ev0.tolist(), "e_max": e_max.tolist(), "p_v": setup.p_v.tolist(),
         "v_r0": v_r0.tolist()}, part))

    # Stage I: the position stays in the tube while e_v stays in its funnel
    if setup.law == "feedforward":
        checks.append(CheckResult(
            "stage1_invariance", "zeta = z_max = max(max_k ||x0_k - c_k(0)|| / rho(0), 1 / kappa) "
                                 "< 1: ||x - c|| <= zeta rho for all t while |e_v| <= gamma_v "
                                 "(feedforward law)",
            zeta < 1.0, 1.0, zeta, 1.0 - zeta, {"t": 0.0},
            {"kappa": setup.kappa, "z0_per_agent": z0.tolist()}, part))
        vmargin = setup.velocity_limit[None, :] - bound["velocity"]
        checks.append(CheckResult(
            "feas1", "velocity |v_i| <= |c_i'| + (|rho'| + beta) zeta + gamma_i <= "
                     "velocity_limit_i on every cell (the feedforward law's eqn:feas1)",
            _nan_min(vmargin) > 0, float(np.min(setup.velocity_limit)),
            float(np.max(bound["velocity"])), _nan_min(vmargin), _worst(vmargin, b),
            {"max_velocity_per_axis": bound["velocity"].max(axis=0).tolist(),
             "velocity_limit": setup.velocity_limit.tolist()}, part))
    else:
        checks.append(CheckResult(
            "stage1_invariance", "e_x(0) = max_k ||x0_k - c_k(0)|| / rho(0) <= z_max < 1: the "
                                 "paper law keeps e_x < 1 while feas1 holds",
            float(np.max(z0)) <= z_max < 1.0, z_max, float(np.max(z0)),
            min(z_max - float(np.max(z0)), 1.0 - z_max), {"t": 0.0},
            {"z0_per_agent": z0.tolist()}, part))
        need = (_agent_norm(b.abs_dc, setup) + b.abs_dr[:, None]
                + _agent_norm(b.gamma_hi + v_err, setup))
        f1 = setup.psi.at_one * setup.vbar - need
        checks.append(CheckResult(
            "feas1", "Psi(1) vbar > ||c'|| + |rho'| + ||gamma_v + error of v_r|| on every cell "
                     "(eqn:feas1 with proven rates, per agent)",
            _nan_min(f1) > 0, float(np.max(need)), setup.psi.at_one * setup.vbar, _nan_min(f1),
            _worst(f1, b), {"v_bar": setup.vbar, "L_c": l_c, "L_r": l_r}, part))

    # Stage II: feas2 with the proven abar_r, then the zero-order hold at dt
    m_lo, m_hi = setup.mass_ratio
    drift = setup.w_bar[None, :] + a_r + b.gamma_rate
    avail = setup.psi.at_one * setup.taubar[None, :] / m_hi
    f2 = avail - drift
    checks.append(CheckResult(
        "feas2", "Psi(1) taubar / m_hi > wbar + abar_r + |gamma_v'| per axis and cell, abar_r "
                 "proven (eqn:feas2)",
        _nan_min(f2) > 0, float(np.max(drift)), float(np.min(avail)), _nan_min(f2),
        _worst(f2, b), {"a_r_bar_proven": a_r.max(axis=0).tolist(),
                        "w_bar": setup.w_bar.tolist(), "mass_ratio": [m_lo, m_hi]}, part))
    frac = np.clip(drift * m_hi / setup.taubar[None, :], 0.0, 1.0)
    eps_star = setup.consts.inverse(frac)
    s2 = (1.0 - eps_star) * b.gamma_lo - drift * setup.dt - v_err
    s3 = b.gamma_lo - v_err - (setup.taubar[None, :] / m_lo + drift) * setup.dt
    sd = np.minimum(s2, s3)
    checks.append(CheckResult(
        "sampled_data", f"zero-order hold at dt = {setup.dt:g} s: (1 - eps*) gamma_min >= "
                        "(wbar + abar_r + |gamma'|) dt and (taubar / m_lo + wbar + abar_r + "
                        "|gamma'|) dt <= gamma_min, per axis and cell",
        _nan_min(sd) > 0 and _nan_min(f2) > 0, 0.0, _nan_min(sd), _nan_min(sd), _worst(sd, b),
        {"dt": setup.dt, "drift_margin": _nan_min(s2), "one_step_margin": _nan_min(s3)}, part))

    summary = {"law": setup.law, "agent_radius": setup.agent_radius, "zeta": zeta,
               "kappa": setup.kappa if setup.law == "feedforward" else None,
               "a_r_bar_proven": a_r.max(axis=0).tolist(), "dt": setup.dt,
               "cells": int(b.t_lo.size), "mass_ratio": [m_lo, m_hi],
               "w_bar": setup.w_bar.tolist(), "start_set": start_set}
    if setup.declared_a_r_bar is not None:
        declared = np.broadcast_to(setup.declared_a_r_bar, a_r.shape[1:])
        summary["a_r_bar_declared"] = declared.tolist()
        summary["a_r_bar_declared_holds"] = bool(np.all(declared >= a_r.max(axis=0)))
    return checks, summary


def _round_down(x: float, digits: int = 4) -> float:
    """x rounded down to ``digits`` significant digits (a number a person reads)."""
    if not (math.isfinite(x) and x > 0):
        return x
    step = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.floor(x / step) * step * (1.0 - 4 * EPS)


def _reference_at_start(setup: TrackingSetup, x0: np.ndarray, c0: np.ndarray, dc0: np.ndarray,
                        rho0: float, drho0: float) -> np.ndarray:
    """v_r(0) of the law at x0 (the agent radius rho0 and its rate drho0)."""
    e0 = x0 - c0
    if setup.law == "feedforward":
        beta0 = _to_axes(setup.kappa * _agent_norm(setup.p_v[None, :], setup), setup)[0]
        return dc0 + (drho0 - beta0) * e0 / rho0
    d = e0.reshape(setup.agents, setup.block)
    dist = np.linalg.norm(d, axis=1, keepdims=True)
    gain = setup.psi(dist / rho0) * setup.vbar
    return np.where(dist > 0, -d / np.where(dist > 0, dist, 1.0) * gain, 0.0).reshape(-1)


def _start_set(setup: TrackingSetup, z_max: float, e_max: np.ndarray, c0: np.ndarray,
               dc0: np.ndarray, rho0: float, drho0: float, z0: np.ndarray, ev0: np.ndarray,
               v_r0: np.ndarray) -> dict[str, Any]:
    """The set of starts the tracking proof covers, as the certificate states it.

    ``velocity_box`` is a plain inner box of it in v(0): |v_i(0) - centre_i| <= half_width_i
    for any x(0) of the position ball, since |v_r,i(0) - centre_i| is at most
    |rho'(0) - beta(0)| z_max (feedforward, centre c'(0)) or Psi(z_max) vbar (paper, centre 0).
    """
    if setup.law == "feedforward":
        beta0 = _to_axes(setup.kappa * _agent_norm(setup.p_v[None, :], setup), setup)[0]
        centre, spread = dc0, np.abs(drho0 - beta0) * z_max
    else:
        centre, spread = np.zeros_like(dc0), np.full_like(dc0, setup.psi(z_max) * setup.vbar)
    return {"label": "proven",
            "statement": "tracking is proven for every start x(0), v(0) with "
                         "max_k ||x_k(0) - c_k(0)|| <= z_max * rho(0) and "
                         "|v_i(0) - v_r,i(0)| <= e_max_i on every axis (v_r(0) of the law at x(0))",
            "z_max": z_max, "e_max": e_max.tolist(), "rho0": rho0, "c0": c0.tolist(),
            "position_radius": z_max * rho0,
            "velocity_box": {"centre": centre.tolist(), "half_width": (e_max - spread).tolist()},
            "declared_start": {"z0": z0.tolist(), "e_v0": ev0.tolist(), "v_r0": v_r0.tolist()}}


def start_set_line(start: dict[str, Any] | None) -> str:
    """The start set in one line a person reads (verify, inspect, the ONNX metadata)."""
    if not isinstance(start, dict) or "z_max" not in start:
        return "start set: not stated"
    fmt = lambda xs: "[" + ", ".join(f"{float(x):.4g}" for x in xs) + "]"  # noqa: E731
    box = start.get("velocity_box") or {}
    half = box.get("half_width") or []
    plain = (f"; e.g. any v(0) with |v(0) - {fmt(box['centre'])}| <= {fmt(half)}"
             if half and min(half) > 0 else
             "; no plain velocity box: v(0) must follow v_r(0) at x(0)")
    declared = start.get("declared_start") or {}
    inside = ""
    if declared.get("z0") and declared.get("e_v0"):
        z0, ev0 = max(declared["z0"]), max(declared["e_v0"])
        ok = z0 <= start["z_max"] and all(e <= m for e, m in zip(declared["e_v0"],
                                                                  start["e_max"]))
        inside = (f"; the declared x0, v0 {'lie inside' if ok else 'lie OUTSIDE'} "
                  f"(||z(0)|| {z0:.4g}, |e_v(0)| {ev0:.4g})")
    return (f"start set (proven): ||x_k(0) - c_k(0)|| <= {start['position_radius']:.4g} "
            f"(z_max {start['z_max']:.4g} of rho(0) {start['rho0']:.4g}) and "
            f"|v(0) - v_r(0)| <= {fmt(start['e_max'])}{inside}{plain}")


def _axes(value: Any, m: int, block: int, key: str, where: Any) -> np.ndarray:
    """A setting as (m,): a scalar, m values, or one agent's ``block`` values for every agent."""
    from pinstt.errors import ConfigError

    arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if arr.size == 1:
        arr = np.full(m, float(arr[0]))
    elif arr.size == block and block != m:
        arr = np.tile(arr, m // block)
    if arr.size != m or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{where}: key '{key}' must be a finite number or {m} numbers "
                          f"(or {block} per agent), got {value!r}")
    return arr


def mass_ratio_range(system: dict[str, Any], where: Any) -> tuple[float, float]:
    """``system.mass_ratio`` as (m_lo, m_hi): true mass over nominal, default (1, 1)."""
    from pinstt.errors import ConfigError

    value = system.get("mass_ratio", [1.0, 1.0])
    vals = [float(v) for v in np.atleast_1d(np.asarray(value, dtype=float)).ravel()]
    if len(vals) == 1:
        vals = [min(1.0, vals[0]), max(1.0, vals[0])]
    if len(vals) != 2 or not all(math.isfinite(v) and v > 0 for v in vals) or vals[0] > vals[1]:
        raise ConfigError(f"{where}: key 'system.mass_ratio' must be [lo, hi] with 0 < lo <= hi "
                          f"(true mass / nominal mass), got {value!r}")
    return vals[0], vals[1]


def tracking_setup(case: Any, spec: Any) -> TrackingSetup:
    """The controller and model class of a case (``CaseConfig``) for a spec's signal layout."""
    from pinstt.certify.psi import make_psi
    from pinstt.errors import ConfigError

    system, ctrl, where = case.system, case.controller, case.path
    m, agents, block = spec.layout.dim, spec.layout.n_agents, spec.layout.agent_dim
    law = ctrl.get("law", "feedforward")
    if law not in LAWS:
        raise ConfigError(f"{where}: key 'controller.law' must be one of {LAWS}, got {law!r}")
    kappa = float(ctrl.get("kappa", 1.5))
    if not (math.isfinite(kappa) and kappa > 1.0):
        raise ConfigError(f"{where}: key 'controller.kappa' must be a number > 1, got {kappa!r}")
    psi = make_psi(ctrl.get("psi"))
    vel = _axes(system["velocity_limit"], m, block, "system.velocity_limit", where)
    vbar = float(np.min(_axes(ctrl.get("velocity_limit", system["velocity_limit"]), m, block,
                              "controller.velocity_limit", where)))
    declared = ctrl.get("a_r_bar")
    agent_radius = ctrl.get("agent_radius", "shared")
    if agent_radius not in AGENT_RADII:
        raise ConfigError(f"{where}: key 'controller.agent_radius' must be one of {AGENT_RADII}, "
                          f"got {agent_radius!r}")
    return TrackingSetup(
        law=law, psi=psi, consts=psi.constants(), vbar=vbar, kappa=kappa, velocity_limit=vel,
        taubar=_axes(system["acceleration_limit"], m, block, "system.acceleration_limit", where),
        p_v=_axes(ctrl["p_v"], m, block, "controller.p_v", where),
        q_v=_axes(ctrl["q_v"], m, block, "controller.q_v", where),
        mu_v=_axes(ctrl["mu_v"], m, block, "controller.mu_v", where),
        w_bar=_axes(system.get("disturbance_bound", 0.0), m, block, "system.disturbance_bound",
                    where),
        mass_ratio=mass_ratio_range(system, where), dt=float(case.simulation["dt"]),
        tolerance=float(case.tube["float_tolerance"]), agents=agents, block=block,
        declared_a_r_bar=None if declared is None else _axes(declared, m, block,
                                                             "controller.a_r_bar", where),
        agent_radius=agent_radius)
