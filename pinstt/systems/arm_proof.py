"""The tracking part of an arm's certificate, for any arm driven by the task-space law of
:mod:`pinstt.systems.arm_control` (docs/franka.md, "What the certificate proves for the arm";
docs/two-link.md).

An arm's proof module gives the joint region its proof covers, as an :class:`ArmRegion`: cells
of joint angles, the sound enclosures of M, M^-1, C(q, qdot) qdot, the unmodelled gravity and
the end-effector Jacobian on each cell, a bound of the force disturbance's joint torque, bounds
of each joint's distance to the end-effector, and its own check that q(t) stays in the region.
This module makes every other check from them, so each arm states only what differs: its model
and its region. Every check is a ``CheckResult`` of part ``tracking``; a bound is only ever what
an enclosure proves, and a value at one posture is only ever shown as a witness that a condition
fails, never as a bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.certify.checks import CheckResult
from pinstt.errors import ConfigError

PART = "tracking"


@dataclass
class ArmRegion:
    """Where an arm's joints stay and its dynamics there (N cells of n joints).

    enc: the enclosures on the cells ``enc.q_lo, enc.q_hi`` (:class:`franka_bounds.Enclosures`).
    force_torque: (N, n) bound of |(J^T f)_i| for the model class's end-effector force.
    distances: (n,) D_j >= ||p_ee - o_j|| on the region (so ||J e_j|| <= D_j).
    box_check: the check that q(t) stays in the cells (passed only if proven).
    summary: the certificate's ``joint_box`` entry.
    mass_at: exact M at postures (K, n) -> (K, n, n), for the witnesses.
    """

    enc: Any
    force_torque: np.ndarray
    distances: np.ndarray
    box_check: CheckResult
    summary: dict[str, Any]
    mass_at: Callable[[np.ndarray], np.ndarray]


def payload_range(system: dict[str, Any], where: Any) -> tuple[float, float]:
    """``system.payload_mass`` as (lo, hi) kg; a single number m means [0, m]; default 0."""
    value = system.get("payload_mass", 0.0)
    vals = [float(v) for v in np.atleast_1d(np.asarray(value, dtype=float)).ravel()]
    if len(vals) == 1:
        vals = [0.0, vals[0]]
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals) or not 0 <= vals[0] <= vals[1]:
        raise ConfigError(f"{where}: key 'system.payload_mass' must be m >= 0 or [lo, hi] with "
                          f"0 <= lo <= hi (kg), got {value!r}")
    return vals[0], vals[1]


def force_bound(system: dict[str, Any]) -> float:
    """|f_a| <= this (N) per world axis: the largest of ``system.disturbance_bound``."""
    return float(np.max(np.atleast_1d(np.asarray(system.get("disturbance_bound", 0.0), float))))


def sigma_bounds(jm: np.ndarray, jr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell: lower bound of sigma_min(J) and upper bound of ||J||_2 (Weyl for singular
    values: |sigma_k(J) - sigma_k(J_c)| <= ||J - J_c||_2 <= ||J_r||_F)."""
    from pinstt.intervals.matrix import spectral_norm_bound

    sv = np.linalg.svd(jm, compute_uv=False)                # (N, m)
    rad = spectral_norm_bound(jr) + 1e-13 * (1 + sv[:, 0])  # + svd's own error, generously
    return np.maximum(sv[:, -1] - rad, 0.0), sv[:, 0] + rad


def jdot_bound(distances: np.ndarray, qd_bar: np.ndarray) -> float:
    """Upper bound of ||dJ/dt||_2 for |qdot_i| <= qd_bar_i, every q, of a chain of revolute
    joints with ||p_ee - o_j|| <= D_j: column j is z_j x d_j with z_j' = w_{j-1} x z_j and
    d_j' = w_{j-1} x d_j + sum_{k>=j} z_k x d_k qdot_k, so
    ||J_j'|| <= 2 D_j sum_{k<j} qd_k + sum_{k>=j} D_k qd_k."""
    d = np.asarray(distances, dtype=float)
    cols = [2 * d[j] * qd_bar[:j].sum() + (d[j:] * qd_bar[j:]).sum() for j in range(d.size)]
    return float(np.sqrt(np.sum(np.square(cols))) * (1 + 1e-12))


def scaling_lipschitz(ctl: Any) -> float:
    """Lipschitz constant in the inf-norm of the joint-speed scaling y -> y / max(1, max_i
    |y_i| / cap_i): the radial retraction onto the unit ball of the weighted norm max_i |y_i| /
    cap_i is 2-Lipschitz in that norm, so 2 cap_max / cap_min in the inf-norm (2 for equal
    caps)."""
    cap = np.asarray(ctl.qdot_r_cap, dtype=float)
    return 2.0 * float(cap.max() / cap.min())


def pinv_bound(sigma_lo: np.ndarray | float, lam: float) -> np.ndarray:
    """Upper bound of ||J^+||_2 = max sigma / (sigma^2 + lam^2) over sigma >= sigma_lo."""
    s = np.asarray(sigma_lo, dtype=float)
    return np.where(s > lam, s / (s ** 2 + lam ** 2), 1.0 / (2 * max(lam, 1e-300)))


def reference_rate_bound(ctl: Any, distances: np.ndarray, qd_bar: np.ndarray, jnorm: float,
                         r_min: float, dc_max: float, dr_max: float, *, sigma_lo: float = 0.0,
                         task_dim: int = 3, tip_speed: float | None = None) -> dict[str, float]:
    """Sound bound of |d qdot_r,i / dt| for every joint (docs/franka.md): y = pull + J^+ (v_r -
    J pull), qdot_r = y / max(1, max_i |y_i| / cap_i) (:func:`scaling_lipschitz`), with
    ||J^+|| <= 1/(2 lambda), ||d J^+/dt|| <= 2.25 ||J'|| / lambda^2, the paper law's
    ||v_r'|| <= vbar M (||x'|| + ||c'|| + |r'|) / r with ||x'|| <= ||J|| ||qdot||, and
    ||pull'|| <= k_n ||qdot||.

    With ``tip_speed`` (a bound of ||x'|| while e_v is in its funnel) the tighter forms are used
    (docs/two-link.md): that ||x'||; ||J^+|| <= :func:`pinv_bound` of ``sigma_lo``, the lower
    bound of sigma_min(J) on the region; d J^+/dt = (I - J^+ J) J'^T A^-1 - J^+ J' J^+ with
    A = J J^T + lam^2 I and I - J^+ J = lam^2 (J^T J + lam^2 I)^-1, so ||d J^+/dt|| <= ||J'||
    (kappa / (sigma_lo^2 + lam^2) + ||J^+||^2), kappa = lam^2 / (sigma_lo^2 + lam^2) for a
    square J (``task_dim`` = n), else 1; and the scaling is the identity (1-Lipschitz) where
    ||y|| <= ||pull|| + ||J^+|| (||v_r|| + ||J|| ||pull||) stays within every cap."""
    lam = ctl.dls_damping
    if lam <= 0:
        return {"bound": math.inf, "reason": "dls_damping = 0: J^+ is unbounded near singularities"}
    if not r_min > 0:
        return {"bound": math.inf, "reason": "the tube's proven radius bound is not positive"}
    m_psi = ctl.psi.constants().map_lipschitz
    qd2 = float(np.linalg.norm(qd_bar))
    jdot = jdot_bound(distances, qd_bar)
    k_n = ctl.nullspace_gain
    pull = math.sqrt(qd_bar.size) * ctl.nullspace_speed if k_n > 0 else 0.0
    dpull = k_n * qd2
    v_r = ctl.psi.at_one * ctl.vbar
    speed = jnorm * qd2 if tip_speed is None else tip_speed
    dv_r = ctl.vbar * m_psi * (speed + dc_max + dr_max) / r_min
    scaling = scaling_lipschitz(ctl)
    if tip_speed is None:
        jp, djp = 1.0 / (2 * lam), 2.25 * jdot / lam ** 2
    else:
        jp = float(pinv_bound(sigma_lo, lam))
        inv = 1.0 / (sigma_lo ** 2 + lam ** 2)
        kappa = lam ** 2 * inv if task_dim == qd_bar.size else 1.0
        djp = jdot * (kappa * inv + jp ** 2) * (1 + 1e-12)
        if (pull + jp * (v_r + jnorm * pull)) * (1 + 1e-12) <= float(np.min(ctl.qdot_r_cap)):
            scaling = 1.0
    dy = dpull + djp * (v_r + jnorm * pull) + jp * (dv_r + jdot * pull + jnorm * dpull)
    return {"bound": float(scaling * dy * (1 + 1e-9)), "jdot": jdot, "dv_r": dv_r,
            "pinv": jp, "pinv_rate": djp, "y_rate": dy}


def tube_rates(params: Any, f32_errors: tuple[float, float]) -> tuple[Any, float, float, float]:
    """(curvature bounds on 2000 cells of [0, t_f], max ||c'||, max |r'|, min r): the tube's
    proven rates and radius, widened by the float32 model's errors."""
    from pinstt.certify.curvature import curvature_bounds

    edges = np.linspace(0.0, float(params.t_final), 2001)
    cb = curvature_bounds(params, edges[:-1], edges[1:])
    dc_max = float(np.max(np.linalg.norm(cb.abs_dc, axis=1))) + f32_errors[1]
    dr_max = float(np.max(cb.abs_dr)) + f32_errors[1]
    r_min = float(np.min(cb.r_lo)) - f32_errors[0]
    return cb, dc_max, dr_max, r_min


def arm_checks(case: Any, plant: Any, ctl: Any, params: Any, c0: np.ndarray, r0: float,
               f32_errors: tuple[float, float],
               region_of: Callable[[np.ndarray, Any], ArmRegion], *, damping: float,
               law: str, model_class: dict[str, Any], tight: bool = True
               ) -> tuple[list[CheckResult], dict[str, Any]]:
    """Every tracking check of ``plant`` driven by ``ctl`` along the tube ``params``.

    ``region_of(qd_bar, cb)`` gives the region for joint speeds |qdot_i| <= qd_bar_i and the
    tube's curvature bounds ``cb``; ``damping`` bounds the unmodelled viscous friction;
    ``law`` and ``model_class`` are reported as they are. ``tight``: bound the joint
    reference's rate with the tighter forms of :func:`reference_rate_bound` (False: the first
    forms, which the Franka's certificate was made with).
    """
    taubar, qdot_lim = plant.input_limit, plant.velocity_limit
    n = taubar.size
    fun = ctl.funnel
    p_v, q_v, mu_v = fun.p_v, fun.q_v, fun.mu_v
    gamma_max = np.maximum(p_v, q_v)
    gamma_min = np.minimum(p_v, q_v)
    gamma_rate = mu_v * np.abs(p_v - q_v)
    qd_bar = ctl.qdot_r_cap + gamma_max          # |qdot| <= |qdot_r| + gamma while in the funnel
    dt = float(case.simulation["dt"])
    checks: list[CheckResult] = []
    cb, dc_max, dr_max, r_min = tube_rates(params, f32_errors)

    # 1. joint speed by construction: |qdot_i| < cap_i + gamma_i <= qdot_bar_i
    sp = qdot_lim - qd_bar
    checks.append(CheckResult(
        "joint_speed", "while e_v is in its funnel |qdot_i| <= alpha qdot_bar_i + max gamma_i "
                       "< qdot_bar_i (the joint reference is capped at alpha qdot_bar)",
        bool(np.min(sp) > 0), float(np.min(qdot_lim)), float(np.max(qd_bar)), float(np.min(sp)),
        {"joint": int(np.argmin(sp)) + 1}, {"qdot_bound": qd_bar.tolist()}, PART))

    # 2. initial velocity error (the arm starts at rest at q0)
    x_0, jac0 = plant.kin.position_jacobian(plant.q0)
    _, qd_r0 = ctl.joint_reference(x_0, plant.q0[None, :], jac0, c0, r0)
    consts = ctl.psi.constants()
    m_psi = consts.map_lipschitz
    v_err = ctl.vbar * m_psi * f32_errors[0] / max(r0 - f32_errors[0], 1e-300) \
        / (2 * max(ctl.dls_damping, 1e-300)) * scaling_lipschitz(ctl)  # ||J^+|| ||dv_r/dc||
    m0 = p_v - np.abs(qd_r0[0]) - v_err
    checks.append(CheckResult(
        "initial_velocity", "|e_v(0)| = |qdot_r(0)| < p_v per joint (the arm starts at rest; "
                            "less the float32 tube's effect on qdot_r)",
        bool(np.min(m0) > 0), float(np.min(p_v)), float(np.max(np.abs(qd_r0))),
        float(np.min(m0)), {"joint": int(np.argmin(m0)) + 1},
        {"qdot_r0": qd_r0[0].tolist(), "x0_posture": plant.q0.tolist()}, PART))

    # 3. the region: the arm's own argument that q(t) stays in it
    region = region_of(qd_bar, cb)
    enc = region.enc
    lo, hi = enc.q_lo, enc.q_hi
    checks.append(region.box_check)

    # 4. Stage I in task space over the region (the feas1 analogue of franka_control.stage1_check)
    sig_lo, jn_hi = sigma_bounds(*enc.jac)
    col = np.asarray(region.distances, dtype=float)   # ||J e_j|| <= D_j for every q in it
    jn_hi = np.minimum(jn_hi, float(np.sqrt(np.sum(col ** 2))) * (1 + 1e-12))
    jnorm = float(np.max(jn_hi))
    lam = ctl.dls_damping
    pinv = pinv_bound(sig_lo, lam)
    cap = float(ctl.qdot_r_cap.min())
    # the posture term (I - J^+ J) pull: ||I - J^+ J||_2 <= 1 and each |pull_i| <= nullspace_speed,
    # so it takes up to sqrt(n) nullspace_speed of the cap in the inf-norm; with damping it also
    # moves the end-effector, ||J (I - J^+ J)||_2 = max sigma lam^2 / (sigma^2 + lam^2) <= lam / 2
    null = math.sqrt(n) * ctl.nullspace_speed if ctl.nullspace_gain > 0 else 0.0
    speed = np.minimum(ctl.vbar, max(cap - null, 0.0) / pinv)
    shrink = sig_lo ** 2 / (sig_lo ** 2 + lam ** 2) if lam > 0 else (sig_lo > 0).astype(float)
    available = ctl.psi.at_one * speed * shrink
    required = (dc_max + dr_max + jn_hi * float(np.linalg.norm(gamma_max))
                + 0.5 * lam * null * (1 + 1e-12))
    s1 = available - required
    k1 = int(np.argmin(s1))
    witness = _sigma_witness(plant, lo, hi)
    checks.append(CheckResult(
        "stage1", f"Psi(1) min(vbar, (cap - sqrt({n}) nullspace_speed) / ||J^+||) "
                  "sigma_min(J J^+) > ||c'|| + |r'| + ||J|| ||gamma_v|| + "
                  f"lam/2 sqrt({n}) nullspace_speed on every cell of the joint box (task-space "
                  "eqn:feas1 through J^+)",
        bool(np.min(s1) > 0), float(required[k1]), float(available[k1]), float(np.min(s1)),
        {"cell_lo": lo[k1].tolist(), "cell_hi": hi[k1].tolist()},
        {"sigma_min_lower_bound": float(np.min(sig_lo)), "jacobian_norm_bound": jnorm,
         "witness": witness}, PART))

    # 5. the joint reference's acceleration: sound while x is in the tube, qdot in the funnel
    # (|qdot| <= qd_bar) and q in the region (jnorm); the checks above say whether those hold
    # while e_v is in its funnel ||x'|| = ||s J J^+ v_r + s J (I - J^+ J) pull + J e_v|| <=
    # Psi(1) vbar + lam/2 ||pull|| + ||J|| ||gamma|| (s <= 1, ||J J^+|| <= 1)
    tip = (ctl.psi.at_one * ctl.vbar + 0.5 * lam * null + jnorm * float(np.linalg.norm(gamma_max))
           ) * (1 + 1e-12) if tight else None
    ref = reference_rate_bound(ctl, col, qd_bar, jnorm, r_min, dc_max, dr_max,
                               sigma_lo=float(np.min(sig_lo)), task_dim=enc.jac[0].shape[1],
                               tip_speed=tip)
    a_r = ref["bound"]

    # 6. Stage II invariance (feas2 analogue) per joint and cell
    mm, mr = enc.mass
    inv_c, inv_r = enc.mass_inv
    lam_lo = enc.eig[0]
    diag_hi_m = np.diagonal(mm + mr, axis1=1, axis2=2)
    fall_diag_lo = 1.0 / diag_hi_m                      # (M^-1)_ii >= 1 / M_ii (Cauchy-Schwarz)
    fall_off = np.broadcast_to((1.0 / lam_lo)[:, None, None], mm.shape)   # |(M^-1)_ij| <= 1/lam
    ok = np.isfinite(inv_r).all(axis=(1, 2))
    neu_lo = np.where(ok[:, None], np.diagonal(inv_c - inv_r, axis1=1, axis2=2), -np.inf)
    neu_abs = np.where(ok[:, None, None], np.abs(inv_c) + inv_r, np.inf)
    a_diag_lo = np.maximum(fall_diag_lo, neu_lo) * (1 - 1e-12)
    a_abs = np.minimum(fall_off, neu_abs) * (1 + 1e-12)
    a_diag_hi = np.minimum((1.0 / lam_lo)[:, None], np.where(ok[:, None], np.diagonal(
        inv_c + inv_r, axis1=1, axis2=2), np.inf)) * (1 + 1e-12)
    coriolis = enc.coriolis[1]
    pay_g = np.abs(enc.payload_gravity[0]) + enc.payload_gravity[1]
    force = region.force_torque
    dbar = coriolis + pay_g + force + damping * qd_bar[None, :]          # (N, n)
    off = a_abs * (1 - np.eye(n))[None]
    coupling = np.einsum("kij,j->ki", off, taubar)
    dist = np.einsum("kij,kj->ki", a_abs, dbar)
    own = a_diag_lo * ctl.psi.at_one * taubar[None, :]
    drift = coupling + dist + a_r + gamma_rate[None, :]
    f2 = own - drift
    per_joint = f2.min(axis=0)
    k2, i2 = np.unravel_index(int(np.argmin(f2)), f2.shape)
    coupling_witness = _coupling_witness(region.mass_at, lo, hi, taubar, ctl.psi.at_one)
    checks.append(CheckResult(
        "feas2", "at e_v,i = +-gamma_i, with the other joints' torques anywhere in their bounds: "
                 "Psi(1) taubar_i (M^-1)_ii > sum_{j!=i} |M^-1_ij| taubar_j + sum_j |M^-1_ij| "
                 "(|C qdot|_j + |g_payload|_j + |J^T f|_j + D qdot_bar_j) + |qddot_r| + |gamma'|, "
                 "per joint on every cell of the joint box (eqn:feas2 in joint space)",
        bool(np.min(f2) > 0), float(drift[k2, i2]), float(own[k2, i2]), float(np.min(f2)),
        {"joint": int(i2) + 1, "cell_lo": lo[k2].tolist(), "cell_hi": hi[k2].tolist()},
        {"margin_per_joint": per_joint.tolist(), "q_ddot_r_bound": a_r,
         "coriolis_bound": coriolis.max(axis=0).tolist(),
         "payload_gravity_bound": pay_g.max(axis=0).tolist(),
         "force_torque_bound": force.max(axis=0).tolist(),
         "coupling_witness": coupling_witness}, PART))

    # 7. the zero-order hold at dt (the point-mass sampled_data conditions, joint-wise)
    frac = np.clip(drift / np.maximum(own, 1e-300) * ctl.psi.at_one, 0.0, 1.0)
    eps_star = consts.inverse(frac)
    s2 = (1.0 - eps_star) * gamma_min[None, :] - drift * dt
    s3 = gamma_min[None, :] - (a_diag_hi * taubar[None, :] + drift) * dt
    sd = np.minimum(s2, s3)
    checks.append(CheckResult(
        "sampled_data", f"zero-order hold at dt = {dt:g} s: (1 - eps*) gamma_min >= drift dt and "
                        "((M^-1)_ii taubar_i + drift) dt <= gamma_min per joint and cell",
        bool(np.min(sd) > 0 and np.min(f2) > 0), 0.0, float(np.min(sd)), float(np.min(sd)),
        {"joint": int(np.unravel_index(int(np.argmin(sd)), sd.shape)[1]) + 1},
        {"dt": dt, "drift_margin": float(np.min(s2)), "one_step_margin": float(np.min(s3))},
        PART))

    from pinstt.systems.franka_bounds import widths

    summary = {
        "law": law, "proven": all(c.passed for c in checks), "dt": dt, "model_class": model_class,
        "joint_box": region.summary,
        "bounds": {"M_eig": [float(np.min(enc.eig[0])), float(np.max(enc.eig[1]))],
                   "M_inv_enclosed_cells": int(ok.sum()),
                   "coriolis_max": float(np.max(coriolis)),
                   "payload_gravity_max": float(np.max(pay_g)),
                   "sigma_min_J_lower": float(np.min(sig_lo)), "J_norm_upper": jnorm,
                   "widths": widths(enc)},
        "q_ddot_r_bound": a_r, "q_ddot_r_terms": {k: v for k, v in ref.items() if k != "bound"},
    }
    failed = [c.name for c in checks if not c.passed]
    if failed:
        summary["reason"] = ("not proven: " + ", ".join(
            f"{c.name} short by {-c.margin:.4g}" if math.isfinite(c.margin) else
            f"{c.name} ({c.detail.get('reason', 'fails')})" for c in checks if not c.passed))
    return checks, summary


def _sigma_witness(plant: Any, lo: np.ndarray, hi: np.ndarray) -> dict[str, Any]:
    """The smallest sigma_min(J) at the cell centres: a posture in the region, shown as
    evidence that Stage I fails for a real reason (not as a bound)."""
    mid = 0.5 * (lo + hi)
    _, jac = plant.kin.position_jacobian(mid)
    sv = np.linalg.svd(jac, compute_uv=False)[:, -1]
    k = int(np.argmin(sv))
    return {"posture": mid[k].tolist(), "sigma_min": float(sv[k])}


def _coupling_witness(mass_at: Callable[[np.ndarray], np.ndarray], lo: np.ndarray,
                      hi: np.ndarray, taubar: np.ndarray, psi_one: float) -> dict[str, Any]:
    """The posture among the cell centres where Psi(1) taubar_i (M^-1)_ii - sum_{j!=i}
    |M^-1_ij| taubar_j is smallest (exact M): where even the torque coupling alone, with no
    disturbance, breaks the joint's funnel."""
    n = taubar.size
    best = (math.inf, None, None)
    for q, m in zip(0.5 * (lo + hi), mass_at(0.5 * (lo + hi))):
        a = np.linalg.inv(m)
        val = psi_one * taubar * np.diag(a) - (np.abs(a) * (1 - np.eye(n))) @ taubar
        i = int(np.argmin(val))
        if val[i] < best[0]:
            best = (float(val[i]), q.tolist(), i + 1)
    return {"margin": best[0], "posture": best[1], "joint": best[2],
            "note": "value at one posture: the condition fails there even with no disturbance "
                    "and q_ddot_r = 0 (evidence, not a bound)"}
