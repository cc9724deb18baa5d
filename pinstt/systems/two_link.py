"""Planar two-link arm in a vertical plane: closed-form Euler-Lagrange dynamics, torque plant.

Joint 1 turns link 1 about the base (angle q1 from the horizontal x axis), joint 2 turns link 2
relative to link 1 (q2); both axes are normal to the plane, gravity points along -y. The
end-effector is the tip of link 2, ``x = (l1 cos q1 + l2 cos(q1 + q2), l1 sin q1 + l2 sin(q1 +
q2))``. From the Lagrangian ``L = T - V`` with link i of mass m_i, first moment s_i = m_i lc_i
about its joint (lc_i: joint to centre of mass) and inertia J_i = I_i + m_i lc_i^2 about its
joint, plus the rotor inertia a_i of joint i (docs/two-link.md):

    M(q)    = [[J1 + J2 + m2 l1^2 + 2 l1 s2 cos q2 + a1,  J2 + l1 s2 cos q2],
               [J2 + l1 s2 cos q2,                         J2 + a2]]
    C(q, qdot) = h [[-qdot2, -(qdot1 + qdot2)], [qdot1, 0]],   h = l1 s2 sin q2
    g(q)    = g0 [(s1 + m2 l1) cos q1 + s2 cos(q1 + q2),  s2 cos(q1 + q2)]

An unmodelled point payload m_p at the end-effector adds m_p to m2, m_p l2 to s2 and m_p l2^2 to
J2. The plant is torque controlled as the Franka's: the robot adds gravity compensation on its
nominal model (no payload), so ``M qddot + C qdot + g = tau_cmd + g_nom + J^T f - D qdot`` on the
true model (:mod:`pinstt.systems.arm`). Shapes: R rollouts, ``q, qdot, tau: (R, 2)``,
``x: (R, 2)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pinstt.control import params
from pinstt.errors import ConfigError
from pinstt.systems import arm
from pinstt.systems.arm import TorqueArm
from pinstt.systems.disturbance import Disturbance, disturbance_from_config

N_JOINTS = 2
GRAVITY = 9.81
#: torque bound (N m) and joint speed bound (rad/s) by default: what the default arm's geared
#: motors give; the tracking proof of docs/two-link.md goes through for them
TAU_BAR = np.array([100.0, 50.0])
QDOT_BAR = 1.5
#: the elbow branch every posture keeps: q2 in (0, pi) ("elbow left" seen from the base)
Q_LOWER = np.array([-np.pi, 0.0])
Q_UPPER = np.array([np.pi, np.pi])
ARM_SCENARIO_KEYS = {"payload_mass", "damping"}
SYSTEM_KEYS = {"model", "initial_state", "initial_joints", "substeps", "integrator", "armature",
               "torque_limit", "velocity_limit", "workspace", "disturbance_bound",
               "link_lengths", "link_masses",
               # the model class of the tracking proof (pinstt.systems.two_link_proof)
               "payload_mass", "damping"}

#: the controller's defaults for this arm (keys of pinstt.systems.arm_control); J is square,
#: so there is no redundancy for a posture term to hold
DEFAULTS: dict[str, Any] = {
    "v_bar": 0.2,                   # m/s, Stage I task-space speed bound
    "speed_fraction": 0.9,          # alpha: |qdot_r,i| <= alpha qdot_bar
    "p_v": 0.1,                     # rad/s, funnel (< (1 - alpha) qdot_bar keeps |qdot| < qdot_bar)
    "q_v": 0.1,
    "mu_v": 0.0,                    # 1/s: a constant funnel
    "dls_damping": 0.01,            # m, lambda of the damped least-squares inverse
    "nullspace_gain": 0.0,
    "nullspace_speed": 0.0,
}


@dataclass(frozen=True)
class TwoLinkParams:
    """Physical parameters: per link length l (m), mass m (kg), centre of mass lc (m from its
    joint), inertia about the centre of mass I (kg m^2); per joint rotor inertia a (kg m^2)."""

    lengths: tuple[float, float] = (0.5, 0.4)
    masses: tuple[float, float] = (2.0, 1.0)
    com: tuple[float, float] = (0.25, 0.2)
    inertias: tuple[float, float] = (2.0 * 0.5 ** 2 / 12, 1.0 * 0.4 ** 2 / 12)
    armature: tuple[float, float] = (0.3, 0.3)
    gravity: float = GRAVITY

    @classmethod
    def uniform(cls, lengths: Any, masses: Any, armature: Any) -> TwoLinkParams:
        """Links as uniform rods of the given lengths and masses."""
        ln = [float(v) for v in lengths]
        ms = [float(v) for v in masses]
        ar = [float(v) for v in armature]
        return cls((ln[0], ln[1]), (ms[0], ms[1]), (ln[0] / 2, ln[1] / 2),
                   (ms[0] * ln[0] ** 2 / 12, ms[1] * ln[1] ** 2 / 12), (ar[0], ar[1]))

    def link_terms(self) -> tuple[float, float, float, float, float]:
        """(J1, s1, m2, s2, J2): inertia and first moment of link 1 about joint 1, mass, first
        moment and inertia of link 2 about joint 2 (a payload m_p at the tip adds m_p, m_p l2,
        m_p l2^2 to the last three)."""
        (m1, m2), (c1, c2), (i1, i2) = self.masses, self.com, self.inertias
        return i1 + m1 * c1 * c1, m1 * c1, m2, m2 * c2, i2 + m2 * c2 * c2

    def with_payload(self, payload: float) -> TwoLinkParams:
        """The same arm with a point mass ``payload`` (kg) at the end-effector, merged into
        link 2 (its mass, centre of mass and inertia about that centre)."""
        if payload <= 0.0:
            return self
        l2, m2, c2, i2 = self.lengths[1], self.masses[1], self.com[1], self.inertias[1]
        mass = m2 + payload
        com = (m2 * c2 + payload * l2) / mass
        inertia = i2 + m2 * (c2 - com) ** 2 + payload * (l2 - com) ** 2
        return replace(self, masses=(self.masses[0], mass), com=(self.com[0], com),
                       inertias=(self.inertias[0], inertia))


def mass_matrix(p: TwoLinkParams, q: np.ndarray) -> np.ndarray:
    """M(q) (R, 2, 2) for q (R, 2), rotor inertia included."""
    q = np.atleast_2d(q)
    j1, _, m2, s2, j2 = p.link_terms()
    l1 = p.lengths[0]
    c2 = np.cos(q[:, 1])
    out = np.empty((q.shape[0], 2, 2))
    out[:, 0, 0] = j1 + j2 + m2 * l1 * l1 + 2 * l1 * s2 * c2 + p.armature[0]
    out[:, 0, 1] = out[:, 1, 0] = j2 + l1 * s2 * c2
    out[:, 1, 1] = j2 + p.armature[1]
    return out


def coriolis_matrix(p: TwoLinkParams, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """C(q, qdot) (R, 2, 2) with M' - 2C skew-symmetric (Christoffel symbols of M)."""
    q, dq = np.atleast_2d(q), np.atleast_2d(dq)
    h = p.lengths[0] * p.link_terms()[3] * np.sin(q[:, 1])
    out = np.zeros((q.shape[0], 2, 2))
    out[:, 0, 0] = -h * dq[:, 1]
    out[:, 0, 1] = -h * (dq[:, 0] + dq[:, 1])
    out[:, 1, 0] = h * dq[:, 0]
    return out


def gravity_torque(p: TwoLinkParams, q: np.ndarray) -> np.ndarray:
    """g(q) (R, 2): the gradient of the potential energy (gravity along -y)."""
    q = np.atleast_2d(q)
    _, s1, m2, s2, _ = p.link_terms()
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    g2 = p.gravity * s2 * c12
    return np.stack([p.gravity * (s1 + m2 * p.lengths[0]) * c1 + g2, g2], axis=1)


class TwoLinkKinematics:
    """Forward kinematics, position Jacobian and elbow-branch inverse kinematics."""

    def __init__(self, lengths: tuple[float, float]) -> None:
        self.l1, self.l2 = float(lengths[0]), float(lengths[1])
        self.q_lower, self.q_upper = Q_LOWER.copy(), Q_UPPER.copy()

    def position(self, q: np.ndarray) -> np.ndarray:
        """End-effector positions (R, 2) for q (R, 2) or (2,)."""
        q = np.atleast_2d(q)
        a, b = q[:, 0], q[:, 0] + q[:, 1]
        return np.stack([self.l1 * np.cos(a) + self.l2 * np.cos(b),
                         self.l1 * np.sin(a) + self.l2 * np.sin(b)], axis=1)

    def position_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x: (R, 2), J: (R, 2, 2))``."""
        q = np.atleast_2d(q)
        a, b = q[:, 0], q[:, 0] + q[:, 1]
        s1, c1, s12, c12 = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
        jac = np.empty((q.shape[0], 2, 2))
        jac[:, 0, 1], jac[:, 1, 1] = -self.l2 * s12, self.l2 * c12
        jac[:, 0, 0] = -self.l1 * s1 + jac[:, 0, 1]
        jac[:, 1, 0] = self.l1 * c1 + jac[:, 1, 1]
        x = np.stack([self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12], axis=1)
        return x, jac

    def inverse_kinematics(self, x: np.ndarray) -> np.ndarray:
        """Joint angles (2,) with q2 in (0, pi) putting the end-effector at ``x: (2,)``;
        ConfigError if x is outside the open annulus |l1 - l2| < ||x|| < l1 + l2."""
        x = np.asarray(x, dtype=float).reshape(2)
        rho = float(np.hypot(x[0], x[1]))
        lo, hi = abs(self.l1 - self.l2), self.l1 + self.l2
        if not lo < rho < hi:
            raise ConfigError(f"system.initial_state {x.tolist()}: at distance {rho:.4g} m from "
                              f"the base; the arm reaches {lo:.4g} < ||x|| < {hi:.4g} m")
        cos2 = (rho * rho - self.l1 ** 2 - self.l2 ** 2) / (2 * self.l1 * self.l2)
        q2 = float(np.arccos(np.clip(cos2, -1.0, 1.0)))
        q1 = float(np.arctan2(x[1], x[0])
                   - np.arctan2(self.l2 * np.sin(q2), self.l1 + self.l2 * np.cos(q2)))
        return np.array([(q1 + np.pi) % (2 * np.pi) - np.pi, q2])


class TwoLinkArm(TorqueArm):
    """Torque-controlled planar two-link arm (Plant protocol): x = end-effector, u = torque.

    Parameters
    ----------
    model: the nominal arm (what the gravity compensation knows).
    q0: (2,) start posture; default: inverse kinematics of ``x0``.
    payload_mass: unmodelled point mass (kg) at the end-effector (true model only).
    damping: unmodelled viscous joint friction (N m s / rad).
    force: 2-D end-effector force disturbance (N per axis; default none).
    torque_limit, velocity_limit: (2,) taubar (N m) and qdot_bar (rad/s); logged, never clipped.
    """

    signal_dim = 2
    input_dim = N_JOINTS
    controller_label = "two-link task-space two-stage"
    controller_defaults = DEFAULTS

    def __init__(self, model: TwoLinkParams | None = None, *, q0: np.ndarray | None = None,
                 x0: np.ndarray | None = None, payload_mass: float = 0.0, damping: float = 0.0,
                 force: Disturbance | None = None, substeps: int = 1, integrator: str = "euler",
                 torque_limit: Any = TAU_BAR, velocity_limit: Any = QDOT_BAR,
                 name: str = "nominal") -> None:
        """Build the nominal and true models and the start posture; call :meth:`reset`."""
        self._set_limits(torque_limit, velocity_limit, integrator, substeps)
        if not (payload_mass >= 0 and damping >= 0):
            raise ConfigError("scenario.payload_mass and scenario.damping must be >= 0")
        self.nominal = TwoLinkParams() if model is None else model
        self.payload_mass, self.damping, self.name = float(payload_mass), float(damping), name
        self.true = self.nominal.with_payload(self.payload_mass)
        self.force = force if force is not None else Disturbance(2)
        if self.force.dim != 2:
            raise ConfigError("scenario: the end-effector force disturbance must be 2-D")
        self.kin = TwoLinkKinematics(self.nominal.lengths)
        if q0 is None:
            q0 = self.kin.inverse_kinematics(np.zeros(2) if x0 is None else np.asarray(x0))
        self.q0 = np.asarray(q0, dtype=float).reshape(N_JOINTS)
        self.reset(1)

    def accelerations(self, q: np.ndarray, dq: np.ndarray, tau_cmd: np.ndarray,
                      f: np.ndarray) -> np.ndarray:
        """qddot (R, 2) = M^-1 (tau_cmd + g_nom + J^T f - D qdot - C qdot - g) on the true model."""
        tau = tau_cmd + gravity_torque(self.nominal, q) - gravity_torque(self.true, q)
        tau = tau - np.einsum("rij,rj->ri", coriolis_matrix(self.true, q, dq), dq)
        if np.any(f):
            tau = tau + np.einsum("rij,ri->rj", self.kin.position_jacobian(q)[1], f)
        if self.damping:
            tau = tau - self.damping * dq
        return np.linalg.solve(mass_matrix(self.true, q), tau[:, :, None])[:, :, 0]

    def describe(self) -> dict[str, Any]:
        """JSON-able model, limits, scenario, and the limit violations seen so far."""
        p = self.nominal
        return {"model": "two_link", "link_lengths": list(p.lengths),
                "link_masses": list(p.masses), "armature": list(p.armature),
                "signal_dim": 2, "input_dim": N_JOINTS,
                "input_limit": self._tau_bar.tolist(), "velocity_limit": self._qdot_bar.tolist(),
                "joint_lower": self.kin.q_lower.tolist(), "joint_upper": self.kin.q_upper.tolist(),
                "initial_joints": self.q0.tolist(), "integrator": self.integrator,
                "substeps": self.substeps,
                "gravity_compensation": "nominal model (payload not included)",
                "scenario": {"name": self.name, "payload_mass": self.payload_mass,
                             "damping": self.damping, "force": self.force.describe()},
                "violations": self.log.as_dict()}


def model_from_config(system_cfg: Mapping[str, Any]) -> TwoLinkParams:
    """The nominal arm of ``system:``: uniform rods of ``link_lengths`` (m) and ``link_masses``
    (kg), rotor inertia ``armature`` (kg m^2) per joint."""
    base = TwoLinkParams()
    lengths = params.vector(system_cfg, "link_lengths", 2, "system", positive=True,
                            default=list(base.lengths))
    masses = params.vector(system_cfg, "link_masses", 2, "system", positive=True,
                           default=list(base.masses))
    armature = params.vector(system_cfg, "armature", 2, "system", nonnegative=True,
                             default=list(base.armature))
    if not any(k in system_cfg for k in ("link_lengths", "link_masses", "armature")):
        return base
    return TwoLinkParams.uniform(lengths, masses, armature)


def from_config(system_cfg: Mapping[str, Any],
                scenario_cfg: Mapping[str, Any] | None = None,
                name: str = "nominal") -> TwoLinkArm:
    """The arm from ``system:`` (keys SYSTEM_KEYS) and one ``scenarios.<name>:`` dict.

    ``initial_state`` is the (2,) end-effector start (inverse kinematics, q2 in (0, pi)),
    ``initial_joints`` a (2,) posture (takes precedence); the scenario holds the force
    disturbance keys (N per axis) and ``payload_mass``, ``damping``.
    """
    params.check_keys(system_cfg, SYSTEM_KEYS, "system")
    if system_cfg.get("model", "two_link") != "two_link":
        raise ConfigError(f"system.model: expected 'two_link', got {system_cfg.get('model')!r}")
    extra, dist = arm.split_scenario(scenario_cfg, ARM_SCENARIO_KEYS)
    q0 = x0 = None
    if "initial_joints" in system_cfg:
        q0 = params.vector(system_cfg, "initial_joints", N_JOINTS, "system")
    elif "initial_state" in system_cfg:
        x0 = params.vector(system_cfg, "initial_state", 2, "system")
    kwargs: dict[str, Any] = {}
    for key in ("payload_mass", "damping"):
        if key in extra:
            kwargs[key] = params.number(extra, key, "scenario", nonnegative=True)
    for key in ("torque_limit", "velocity_limit"):
        if key in system_cfg:
            kwargs[key] = params.vector(system_cfg, key, N_JOINTS, "system", positive=True)
    return TwoLinkArm(model_from_config(system_cfg), q0=q0, x0=x0,
                      force=disturbance_from_config(dist, 2),
                      substeps=system_cfg.get("substeps", 1),
                      integrator=system_cfg.get("integrator", "euler"), name=name, **kwargs)
