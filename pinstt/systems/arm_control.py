"""Task-space tube controller for a torque-controlled arm: paper Sec. 4 with Stage I mapped to
the joints (docs/franka.md, docs/two-link.md).

Stage I (task space, ``eqn:bdvelcon_ball``): ``v_r = -(x - c)/||x - c|| Psi(e_x) vbar``,
``e_x = ||x - c|| / r``, x the end-effector position (m).
Mapping: ``qdot_r = J^+ v_r + N k_n clip(q_rest - q)`` with the damped least-squares inverse
``J^+ = J^T (J J^T + lambda^2 I)^{-1}`` and ``N = I - J^+ J``; then the whole vector is scaled
by ``s = min(1, alpha qdot_bar / max_i |qdot_r,i|)`` so that ``|qdot_r,i| <= alpha qdot_bar``.
Stage II (joint space, ``eqn:rhov``, ``eqn:bdcontrol``): ``e_v = qdot - qdot_r``,
``tau = -diag(Psi(e_v / gamma_v(t))) taubar``.

Only kinematics (x, J from the measurement) are used: no M, C or g. ``|tau_i| <= taubar_i``
holds by construction, and with ``p_v,i <= (1 - alpha) qdot_bar`` the funnel also keeps
``|qdot_i| < qdot_bar``. The plant gives the sizes (n joints, m task axes), its defaults and the
label its descriptions carry.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pinstt.control import params
from pinstt.control.controller import Funnel, funnel_input, reference_velocity
from pinstt.certify.psi import Psi, make_psi
from pinstt.errors import ConfigError
from pinstt.control.loop import ControlOutput, Measurement, TubeSample

ARM_CONTROLLER_KEYS = {"psi", "p_v", "q_v", "mu_v", "a_r_bar", "v_bar", "speed_fraction",
                       "dls_damping", "nullspace_gain", "nullspace_speed", "q_rest"}


def damped_pinv(jac: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares inverse ``(R, n, m)`` of Jacobians ``jac: (R, m, n)``."""
    jac_t = np.swapaxes(jac, 1, 2)
    jjt = jac @ jac_t + (damping * damping) * np.eye(jac.shape[1])
    return jac_t @ np.linalg.inv(jjt)


class ArmTubeController:
    """Paper's two-stage controller with Stage I in task space and Stage II per joint, for an
    arm of n joints whose end-effector moves in an m-D task space.

    Parameters
    ----------
    psi: bounded transformation for both stages.
    vbar: Stage I task-space speed bound (m/s).
    taubar: (n,) torque bound; qdot_bar: (n,) joint speed bound.
    funnel: Stage II funnel over the n joints (rad/s).
    speed_fraction: alpha in (0, 1], cap of |qdot_r,i| as a fraction of qdot_bar.
    dls_damping: lambda (m) of the damped pseudo-inverse.
    q_rest: (n,) posture the nullspace term pulls towards; nullspace_gain k_n (1/s),
        nullspace_speed clip (rad/s) of k_n (q_rest - q).
    """

    def __init__(self, psi: Psi, vbar: float, taubar: np.ndarray, qdot_bar: np.ndarray,
                 funnel: Funnel, q_rest: np.ndarray, *, speed_fraction: float = 0.8,
                 dls_damping: float = 0.05, nullspace_gain: float = 1.0,
                 nullspace_speed: float = 0.2, label: str = "arm task-space two-stage") -> None:
        """Check and store the settings."""
        self.taubar = np.asarray(taubar, dtype=float).ravel()
        n = self.taubar.size
        self.qdot_bar = np.asarray(qdot_bar, dtype=float).reshape(n)
        self.q_rest = np.asarray(q_rest, dtype=float).reshape(n)
        if funnel.dim != n:
            raise ConfigError(f"controller: the arm's funnel needs {n} axes, got {funnel.dim}")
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
        self.label = label

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | None, plant: Any,
                    defaults: Mapping[str, Any]) -> ArmTubeController:
        """Build from a ``controller:`` dict (keys ARM_CONTROLLER_KEYS) over the plant's
        ``defaults`` (every key of ARM_CONTROLLER_KEYS but psi, a_r_bar and q_rest)."""
        cfg = {} if cfg is None else cfg
        params.check_keys(cfg, ARM_CONTROLLER_KEYS, "controller")
        merged = {**defaults, **cfg}
        n = plant.input_dim
        funnel = Funnel(params.vector(merged, "p_v", n, "controller", positive=True),
                        params.vector(merged, "q_v", n, "controller", positive=True),
                        params.vector(merged, "mu_v", n, "controller", nonnegative=True))
        q_rest = params.vector(merged, "q_rest", n, "controller",
                               default=np.asarray(plant.q0).tolist())
        num = {k: params.number(merged, k, "controller") for k in
               ("v_bar", "speed_fraction", "dls_damping", "nullspace_gain", "nullspace_speed")}
        return cls(make_psi(merged.get("psi")), num["v_bar"], plant.input_limit,
                   plant.velocity_limit, funnel, q_rest, speed_fraction=num["speed_fraction"],
                   dls_damping=num["dls_damping"], nullspace_gain=num["nullspace_gain"],
                   nullspace_speed=num["nullspace_speed"], label=plant.controller_label)

    def joint_reference(self, x: np.ndarray, q: np.ndarray, jac: np.ndarray, c: np.ndarray,
                        r: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """``(v_r: (R, m), qdot_r: (R, n))`` for x (R, m), q (R, n), jac (R, m, n), c (m,)."""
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
        """Torques (R, n) from the tube at ``tube.t`` and the arm's measurement."""
        q, dq, jac = meas.extra["q"], meas.extra["dq"], meas.extra["jacobian"]
        v_r, qd_r = self.joint_reference(meas.x, q, jac, tube.c, tube.r)
        gamma = self.funnel.width(tube.t)
        e_v = dq - qd_r
        return ControlOutput(funnel_input(e_v, gamma, self.taubar, self.psi), v_r, e_v, gamma)

    def describe(self) -> dict[str, Any]:
        """JSON-able settings for logs and summaries."""
        return {"controller": self.label, "psi": self.psi.to_config(),
                "v_bar": self.vbar, "tau_bar": self.taubar.tolist(),
                "speed_fraction": self.speed_fraction, "p_v": self.funnel.p_v.tolist(),
                "q_v": self.funnel.q_v.tolist(), "mu_v": self.funnel.mu_v.tolist(),
                "dls_damping": self.dls_damping, "nullspace_gain": self.nullspace_gain,
                "nullspace_speed": self.nullspace_speed, "q_rest": self.q_rest.tolist()}
