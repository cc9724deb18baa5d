"""The design step: what the tracking proof will ask of a tube, before any training.

From the declared limits, the model class, the funnel and the control step alone, per axis:

* the *drift budget* D*: the largest ``wbar + abar_r + |gamma'|`` for which both feas2 and the
  zero-order-hold conditions of :mod:`pinstt.certify.tracking` hold (found by bisection: the
  hold conditions tighten as D grows);
* what that leaves for the tube's own reference rate, ``D* - wbar``, and the smallest radius a
  tube moving at its full rates L_c, L_r can have and still be tracked (c'' = r'' = 0 there, the
  most favourable case): ``r_track = (L_r + beta)(beta zeta + gamma) / (D* - wbar)``;
* the velocity the closed loop may need, ``L_c + (L_r + beta) zeta + gamma`` (feas1), and so the
  centre speed per axis the velocity limit leaves.

When ``D* <= wbar + |gamma'|`` or the funnel alone needs more than the velocity limit, no tube
can be tracked provably: the design says which limit and by how much. Training uses :func:`drift_budget` to hold the tube's
pointwise reference rate inside the budget (the ``tracking`` loss term).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pinstt.certify.tracking import TrackingSetup


def drift_budget(gamma: np.ndarray, setup: TrackingSetup, v_err: float | np.ndarray = 0.0
                 ) -> np.ndarray:
    """Largest drift D (same shape as gamma, per axis) that feas2 and the hold conditions allow.

    gamma: funnel widths (..., m); the conditions are those of ``tracking_checks``:
    ``D < Psi(1) taubar / m_hi``, ``(1 - Psi^-1(D m_hi / taubar)) gamma >= D dt + v_err`` and
    ``(taubar / m_lo + D) dt <= gamma - v_err``. Negative where even D = 0 fails.
    """
    gamma = np.asarray(gamma, dtype=float)
    tau = np.broadcast_to(setup.taubar, gamma.shape)
    m_lo, m_hi = setup.mass_ratio
    dt = setup.dt
    one_step = (gamma - v_err) / dt - tau / m_lo  # condition 3
    top = np.minimum(setup.psi.at_one * tau / m_hi, one_step)

    def ok(d: np.ndarray) -> np.ndarray:
        eps = setup.consts.inverse(np.clip(d * m_hi / tau, 0.0, 1.0))
        return (1.0 - eps) * gamma >= d * dt + v_err

    lo, hi = np.zeros_like(gamma), np.maximum(top, 0.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        good = ok(mid)
        lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
    feasible = ok(np.zeros_like(gamma)) & (top > 0)
    return np.where(feasible, lo, np.minimum(top, -1e-12))


def design(setup: TrackingSetup, l_c: float, l_r: float, r_min: float) -> dict[str, Any]:
    """The a-priori budget of a case (feedforward law), per axis, and a verdict."""
    gamma = setup.p_v  # the widest the funnel gets
    agents = gamma.reshape(setup.agents, setup.block)
    beta = np.repeat(setup.kappa * np.linalg.norm(agents, axis=1), setup.block)
    zeta = 1.0 / setup.kappa
    rate = setup.mu_v * (setup.p_v - setup.q_v)
    budget = drift_budget(setup.q_v, setup, setup.tolerance) - setup.w_bar - rate
    need = (l_r + beta) * (beta * zeta + gamma)
    with np.errstate(divide="ignore"):
        r_track = np.where(budget > 0, need / np.where(budget > 0, budget, 1.0), math.inf)
    velocity = l_c + (l_r + beta) * zeta + gamma
    problems = []
    if np.any(budget <= 0):
        i = int(np.argmin(budget))
        problems.append(
            f"axis {i}: the input limit taubar = {setup.taubar[i]:g} cannot absorb the disturbance "
            f"wbar = {setup.w_bar[i]:g} plus the funnel's own rate at dt = {setup.dt:g} s "
            f"(budget {budget[i]:+.4g} m/s^2): raise the input limit, or lower wbar, dt or the "
            "funnel width")
    floor = beta * zeta + gamma  # the speed the closed loop needs even for a tube at rest
    if np.any(floor > setup.velocity_limit):
        i = int(np.argmax(floor - setup.velocity_limit))
        problems.append(
            f"axis {i}: the funnel alone needs speeds up to {floor[i]:.4g} > velocity_limit "
            f"{setup.velocity_limit[i]:g}: narrow the funnel (controller.p_v) or lower kappa")
    speed_cap = setup.velocity_limit - (l_r + beta) * zeta - gamma
    return {"law": setup.law, "funnel": gamma.tolist(), "beta": beta.tolist(), "zeta": zeta,
            "drift_budget": budget.tolist(), "r_track_at_full_rates": r_track.tolist(),
            "r_min": r_min, "velocity_needed": velocity.tolist(),
            "velocity_limit": setup.velocity_limit.tolist(), "problems": problems,
            "centre_speed_cap": speed_cap.tolist(), "L_c": l_c,
            "possible": not problems}


def format_design(d: dict[str, Any], names: list[str]) -> str:
    """The design as a table a person reads."""
    lines = [f"{'axis':<6} {'funnel m/s':>10} {'budget m/s^2':>13} {'r needed m':>11} "
             f"{'v needed':>9} {'v limit':>8}"]
    for i, name in enumerate(names):
        lines.append(f"{name:<6} {d['funnel'][i]:>10.4g} {d['drift_budget'][i]:>13.4g} "
                     f"{d['r_track_at_full_rates'][i]:>11.4g} {d['velocity_needed'][i]:>9.4g} "
                     f"{d['velocity_limit'][i]:>8.4g}")
    worst = max(d["r_track_at_full_rates"])
    lines.append(f"budget: what the tube's own reference rate may use (|c''| + zeta |r''| + "
                 f"(|r'| + beta)(beta zeta + gamma) / r, zeta = {d['zeta']:.3g}); training holds "
                 "the tube to it")
    lines.append(f"a tube moving at its full rates needs r >= {worst:.4g} m there "
                 f"(tube.r_min = {d['r_min']:g}); slower or wider stretches need less")
    cap = min(d["centre_speed_cap"])
    if cap < d["L_c"]:
        lines.append(f"note: the closed loop reaches the velocity limit if the centre moves faster "
                     f"than {cap:.4g} m/s on an axis (L_c = {d['L_c']:g}); training holds it below")
    lines.extend(f"NOT POSSIBLE: {p}" for p in d["problems"])
    if d["possible"]:
        lines.append("design: tracking can be proven for a tube that keeps to the budget")
    return "\n".join(lines)
