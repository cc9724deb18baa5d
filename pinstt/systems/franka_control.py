"""Task-space tube controller for the 7-DOF arm: paper Sec. 4 with Stage I mapped to joints.

Stage I (task space, ``eqn:bdvelcon_ball``): ``v_r = -(x - c)/||x - c|| Psi(e_x) vbar``,
``e_x = ||x - c|| / r``, x the end-effector position (m).
Mapping: ``qdot_r = J^+ v_r + N k_n clip(q_rest - q)`` with the damped least-squares inverse
``J^+ = J^T (J J^T + lambda^2 I)^{-1}`` and ``N = I - J^+ J``; then the whole vector is scaled
by ``s = min(1, alpha qdot_bar / max_i |qdot_r,i|)`` so that ``|qdot_r,i| <= alpha qdot_bar``.
Stage II (joint space, ``eqn:rhov``, ``eqn:bdcontrol``): ``e_v = qdot - qdot_r``,
``tau = -diag(Psi(e_v / gamma_v(t))) taubar``.

Only kinematics (x, J from the measurement) are used: no M, C or g. ``|tau_i| <= taubar_i``
holds by construction, and with ``p_v,i <= (1 - alpha) qdot_bar`` the funnel also keeps
``|qdot_i| < qdot_bar``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pinstt.certify.psi import Psi, make_psi
from pinstt.control import params
from pinstt.control.controller import Funnel, funnel_input, reference_velocity
from pinstt.control.feasibility import Check
from pinstt.errors import ConfigError
from pinstt.control.loop import ControlOutput, Measurement, TubeSample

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

ARM_CONTROLLER_KEYS = {"psi", "p_v", "q_v", "mu_v", "a_r_bar", "v_bar", "speed_fraction",
                       "dls_damping", "nullspace_gain", "nullspace_speed", "q_rest"}


def damped_pinv(jac: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares inverse ``(R, 7, 3)`` of Jacobians ``jac: (R, 3, 7)``."""
    jac_t = np.swapaxes(jac, 1, 2)
    jjt = jac @ jac_t + (damping * damping) * np.eye(jac.shape[1])
    return jac_t @ np.linalg.inv(jjt)


class FrankaTubeController:
    """Paper's two-stage controller with Stage I in task space and Stage II per joint.

    Parameters
    ----------
    psi: bounded transformation for both stages.
    vbar: Stage I task-space speed bound (m/s).
    taubar: (7,) torque bound; qdot_bar: (7,) joint speed bound.
    funnel: Stage II funnel over the 7 joints (rad/s).
    speed_fraction: alpha in (0, 1], cap of |qdot_r,i| as a fraction of qdot_bar.
    dls_damping: lambda (m) of the damped pseudo-inverse.
    q_rest: (7,) posture the nullspace term pulls towards; nullspace_gain k_n (1/s),
        nullspace_speed clip (rad/s) of k_n (q_rest - q).
    """

    def __init__(self, psi: Psi, vbar: float, taubar: np.ndarray, qdot_bar: np.ndarray,
                 funnel: Funnel, q_rest: np.ndarray, *, speed_fraction: float = 0.8,
                 dls_damping: float = 0.05, nullspace_gain: float = 1.0,
                 nullspace_speed: float = 0.2) -> None:
        """Check and store the settings."""
        self.taubar = np.asarray(taubar, dtype=float).reshape(N_JOINTS)
        self.qdot_bar = np.asarray(qdot_bar, dtype=float).reshape(N_JOINTS)
        self.q_rest = np.asarray(q_rest, dtype=float).reshape(N_JOINTS)
        if funnel.dim != N_JOINTS:
            raise ConfigError(f"controller: the arm's funnel needs 7 axes, got {funnel.dim}")
        if not 0.0 < speed_fraction <= 1.0:
            raise ConfigError(f"controller.speed_fraction: must be in (0, 1], got {speed_fraction}")
        if not vbar > 0 or dls_damping < 0 or nullspace_gain < 0 or nullspace_speed < 0:
            raise ConfigError("controller: v_bar must be > 0; dls_damping, nullspace_gain and "
                              "nullspace_speed must be >= 0")
        self.psi, self.vbar, self.funnel = psi, float(vbar), funnel
        self.speed_fraction = float(speed_fraction)
        self.dls_damping = float(dls_damping)
        self.nullspace_gain, self.nullspace_speed = float(nullspace_gain), float(nullspace_speed)
        self.qdot_r_cap = self.speed_fraction * self.qdot_bar

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None, plant: Any) -> FrankaTubeController:
        """Build from a ``controller:`` dict (keys ARM_CONTROLLER_KEYS, defaults DEFAULTS)."""
        cfg = {} if cfg is None else cfg
        params.check_keys(cfg, ARM_CONTROLLER_KEYS, "controller")
        merged = {**DEFAULTS, **cfg}
        funnel = Funnel(params.vector(merged, "p_v", N_JOINTS, "controller", positive=True),
                        params.vector(merged, "q_v", N_JOINTS, "controller", positive=True),
                        params.vector(merged, "mu_v", N_JOINTS, "controller", nonnegative=True))
        q_rest = params.vector(merged, "q_rest", N_JOINTS, "controller",
                               default=np.asarray(plant.q0).tolist())
        num = {k: params.number(merged, k, "controller") for k in
               ("v_bar", "speed_fraction", "dls_damping", "nullspace_gain", "nullspace_speed")}
        return cls(make_psi(merged.get("psi")), num["v_bar"], plant.input_limit,
                   plant.velocity_limit, funnel, q_rest, speed_fraction=num["speed_fraction"],
                   dls_damping=num["dls_damping"], nullspace_gain=num["nullspace_gain"],
                   nullspace_speed=num["nullspace_speed"])

    def joint_reference(self, x: np.ndarray, q: np.ndarray, jac: np.ndarray, c: np.ndarray,
                        r: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(v_r: (R, 3), qdot_r: (R, 7))`` for x (R, 3), q (R, 7), jac (R, 3, 7), c (3,)."""
        v_r = reference_velocity(x, np.asarray(c, dtype=float), r, self.vbar, self.psi)
        jpinv = damped_pinv(jac, self.dls_damping)
        if self.nullspace_gain > 0.0:
            pull = np.clip(self.nullspace_gain * (self.q_rest - q),
                           -self.nullspace_speed, self.nullspace_speed)
            # J^+ v_r + (I - J^+ J) pull = pull + J^+ (v_r - J pull)
            task = v_r - (jac @ pull[:, :, None])[:, :, 0]
            qd = pull + (jpinv @ task[:, :, None])[:, :, 0]
        else:
            qd = (jpinv @ v_r[:, :, None])[:, :, 0]
        peak = np.max(np.abs(qd) / self.qdot_r_cap, axis=1, keepdims=True)
        return v_r, qd / np.maximum(peak, 1.0)

    def __call__(self, tube: TubeSample, meas: Measurement) -> ControlOutput:
        """Torques (R, 7) from the tube at ``tube.t`` and the arm's measurement."""
        q, dq, jac = meas.extra["q"], meas.extra["dq"], meas.extra["jacobian"]
        v_r, qd_r = self.joint_reference(meas.x, q, jac, tube.c, tube.r)
        gamma = self.funnel.width(tube.t)
        e_v = dq - qd_r
        return ControlOutput(funnel_input(e_v, gamma, self.taubar, self.psi), v_r, e_v, gamma)

    def describe(self) -> dict[str, Any]:
        """JSON-able settings for logs and summaries."""
        return {"controller": "franka task-space two-stage", "psi": self.psi.to_config(),
                "v_bar": self.vbar, "tau_bar": self.taubar.tolist(),
                "speed_fraction": self.speed_fraction, "p_v": self.funnel.p_v.tolist(),
                "q_v": self.funnel.q_v.tolist(), "mu_v": self.funnel.mu_v.tolist(),
                "dls_damping": self.dls_damping, "nullspace_gain": self.nullspace_gain,
                "nullspace_speed": self.nullspace_speed, "q_rest": self.q_rest.tolist()}


def _sphere(n: int = 400) -> np.ndarray:
    """(n, 3) near-uniform unit vectors (Fibonacci lattice), deterministic."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0 ** 0.5) * k
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def stage1_check(ctl: FrankaTubeController, jacobians: np.ndarray, L_c: float, L_r: float,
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
