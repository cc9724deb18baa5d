"""The FR3's task-space tube controller: its defaults and the sampled Stage I check
(the law itself, generic over arms, is :mod:`pinstt.systems.arm_control`; docs/franka.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pinstt.control.feasibility import Check
from pinstt.systems.arm_control import ArmTubeController, damped_pinv

#: the arm's controller (:class:`pinstt.systems.arm_control.ArmTubeController`) for the FR3
FrankaTubeController = ArmTubeController
__all__ = ["DEFAULTS", "FrankaTubeController", "damped_pinv", "stage1_check"]

N_JOINTS = 7

#: Defaults tuned for a 1 kHz loop (dt = 0.001 s, the FR3's torque-interface rate) with the
#: paper's torque limits; see docs/franka.md for why 100 Hz needs much wider funnels.
DEFAULTS: dict[str, Any] = {
    "v_bar": 0.8,                   # m/s, Stage I task-space speed bound
    "speed_fraction": 0.8,          # alpha: |qdot_r,i| <= alpha * 2.5 rad/s
    "p_v": 0.3,                     # rad/s, funnel start (<= (1 - alpha) 2.5 keeps |qdot| < 2.5)
    "q_v": 0.1,                     # rad/s, funnel floor
    "mu_v": 2.0,                    # 1/s, funnel decay
    "dls_damping": 0.05,            # m, lambda of the damped least-squares inverse
    "nullspace_gain": 1.0,          # 1/s, k_n of the posture term
    "nullspace_speed": 0.2,         # rad/s, clip of k_n (q_rest - q) per joint
}


def _sphere(n: int = 400) -> np.ndarray:
    """(n, 3) near-uniform unit vectors (Fibonacci lattice), deterministic."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0 ** 0.5) * k
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def stage1_check(ctl: ArmTubeController, jacobians: np.ndarray, L_c: float, L_r: float,
                 t: float | None = None) -> Check:
    """Task-space analogue of ``eqn:feas1`` at postures with Jacobians ``(K, 3, 7)``.

    Available: the inward end-effector speed the reference reaches at the tube boundary in the
    worst direction, ``Psi(1) min(vbar, (cap - sqrt(7) nullspace_speed) / ||J^+ u||_inf)``
    times ``sigma_min(J J^+)``. Required: ``L_c + L_r + ||J||_2 ||gamma_v||_2`` plus the posture
    term's own end-effector motion ``dls_damping / 2 sqrt(7) nullspace_speed``, with gamma_v at
    ``t`` (t = None: the funnel floor q_v; t = 0: p_v). A sufficient, conservative condition.
    """
    jac = np.asarray(jacobians, dtype=float).reshape(-1, 3, N_JOINTS)
    jpinv = damped_pinv(jac, ctl.dls_damping)                              # (K, 7, 3)
    dirs = _sphere()
    per_unit = np.abs(np.einsum("kij,nj->kni", jpinv, dirs)).max(axis=2)    # (K, n) rad/s/(m/s)
    cap = float(ctl.qdot_r_cap.min())
    # (I - J^+ J) pull takes up to sqrt(7) nullspace_speed of the cap (||I - J^+ J||_2 <= 1) and
    # moves the end-effector by up to dls_damping / 2 times that (||J (I - J^+ J)||_2 <= lam / 2)
    null = N_JOINTS ** 0.5 * ctl.nullspace_speed if ctl.nullspace_gain > 0 else 0.0
    speed = np.minimum(ctl.vbar, np.maximum(cap - null, 0.0) / per_unit).min(axis=1)  # (K,)
    jjp = np.einsum("kij,kjl->kil", jac, jpinv)
    shrink = np.linalg.eigvalsh(0.5 * (jjp + np.transpose(jjp, (0, 2, 1))))[:, 0]
    available = ctl.psi.at_one * speed * shrink
    gamma = ctl.funnel.q_v if t is None else ctl.funnel.width(float(t))
    jnorm = np.linalg.norm(jac, ord=2, axis=(1, 2))
    required = (float(L_c) + float(L_r) + jnorm * float(np.linalg.norm(gamma))
                + 0.5 * ctl.dls_damping * null)
    margins = available - required
    return Check(bool(np.all(margins >= 0)), float(margins.min()), {
        "condition": "eqn:feas1 (task space, through J^+ and the joint-speed cap)",
        "available": available.tolist(), "required": required.tolist(),
        "L_c": float(L_c), "L_r": float(L_r), "norm_gamma_v": float(np.linalg.norm(gamma)),
        "jacobian_norm": jnorm.tolist()})
