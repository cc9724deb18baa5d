"""What every torque-controlled arm plant shares: integration, limit watching, measurement.

An arm (Plant protocol) is simulated in joint space: ``q, qdot, tau: (R, n)`` for R rollouts and
n joints; the signal is the end-effector position ``x: (R, m)``. A subclass gives its
kinematics ``kin`` (``position(q)``, ``position_jacobian(q)``, ``q_lower``, ``q_upper``), its
joint accelerations under a torque command and an end-effector force
(:meth:`TorqueArm.accelerations`), its start posture ``q0``, its force disturbance ``force``
(an m-D :class:`~pinstt.systems.disturbance.Disturbance`) and its controller defaults. The
torque command is never clipped: a ``|tau_i| > taubar_i`` is recorded instead, as are joint
speed and joint-limit exits.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinstt.control import params
from pinstt.errors import ConfigError
from pinstt.control.loop import Measurement, TubeSample
from pinstt.systems.disturbance import DISTURBANCE_KEYS


def split_scenario(cfg: Mapping[str, Any] | None,
                   arm_keys: set[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(arm part, disturbance part)`` of a ``scenarios.<name>:`` dict, unknown keys refused:
    the arm part holds ``arm_keys`` (the arm's model changes, e.g. a payload), the rest is an
    end-effector force disturbance."""
    cfg = dict(cfg or {})
    params.check_keys(cfg, arm_keys | DISTURBANCE_KEYS, "scenario")
    if float(cfg.get("position_bound", 0.0) or 0.0) != 0.0:
        raise ConfigError("scenario.position_bound: the arm takes disturbances as end-effector "
                          "forces (bound, N per axis); a position-rate disturbance is not modelled")
    arm = {k: cfg.pop(k) for k in list(cfg) if k in arm_keys}
    return arm, cfg


@dataclass
class ViolationLog:
    """Running record of limit violations (no clipping happens; this only watches)."""

    joints: int
    max_tau_ratio: float = 0.0
    tau_violations: int = 0
    max_qdot: float = 0.0
    qdot_violations: int = 0
    q_violations: int = 0
    steps: int = 0
    per_joint_tau_ratio: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.per_joint_tau_ratio = np.zeros(self.joints)

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly summary."""
        return {"max_tau_ratio": self.max_tau_ratio, "tau_violations": self.tau_violations,
                "max_qdot": self.max_qdot, "qdot_violations": self.qdot_violations,
                "q_violations": self.q_violations, "steps": self.steps,
                "per_joint_tau_ratio": self.per_joint_tau_ratio.tolist()}


class TorqueArm:
    """The shared part of an arm plant: x = end-effector position (m), u = joint torque.

    Subclasses set ``signal_dim`` (m), ``input_dim`` (n), ``controller_label``,
    ``controller_defaults``, and in ``__init__`` ``kin``, ``q0``, ``force``, ``integrator``
    (``"euler"``, semi-implicit, or ``"rk4"``), ``substeps`` and the limits through
    :meth:`_set_limits`; then call :meth:`reset`.
    """

    signal_dim: int
    input_dim: int
    groups = 1
    controller_label: str
    controller_defaults: Mapping[str, Any]

    def _set_limits(self, torque_limit: Any, velocity_limit: Any, integrator: str,
                    substeps: Any) -> None:
        """Check and store taubar, qdot_bar (n,), the integrator and its substeps."""
        n = self.input_dim
        if integrator not in ("euler", "rk4"):
            raise ConfigError(f"system.integrator: expected 'euler' or 'rk4', got {integrator!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ConfigError(f"system.substeps: expected a positive integer, got {substeps!r}")
        self.integrator, self.substeps = integrator, substeps
        self._tau_bar = np.broadcast_to(np.asarray(torque_limit, dtype=float), (n,)).copy()
        self._qdot_bar = np.broadcast_to(np.asarray(velocity_limit, dtype=float), (n,)).copy()
        if not (np.all(self._tau_bar > 0) and np.all(self._qdot_bar > 0)):
            raise ConfigError("system.torque_limit and system.velocity_limit must be > 0")

    @property
    def input_limit(self) -> np.ndarray:
        """(n,) torque bound taubar (N m)."""
        return self._tau_bar.copy()

    @property
    def velocity_limit(self) -> np.ndarray:
        """(n,) joint speed bound (rad/s)."""
        return self._qdot_bar.copy()

    def _new_rollouts(self, rollouts: int) -> None:
        """Per-rollout workspace of the dynamics engine (none by default)."""

    def reset(self, rollouts: int) -> None:
        """R copies at rest at ``q0``; fresh force realisations; a fresh violation log."""
        if isinstance(rollouts, bool) or not isinstance(rollouts, (int, np.integer)) \
                or rollouts < 1:
            raise ConfigError(f"rollouts: must be a positive integer, got {rollouts!r}")
        rollouts = int(rollouts)
        self.rollouts = rollouts
        self.q = np.tile(self.q0, (rollouts, 1))
        self.dq = np.zeros((rollouts, self.input_dim))
        self._new_rollouts(rollouts)
        self.force.reset(rollouts)
        self.log = ViolationLog(self.input_dim)

    def accelerations(self, q: np.ndarray, dq: np.ndarray, tau_cmd: np.ndarray,
                      f: np.ndarray) -> np.ndarray:
        """Joint accelerations (R, n) of every rollout under torque commands (R, n) and
        end-effector forces f (R, m)."""
        raise NotImplementedError

    def _forces(self, t: float, q: np.ndarray, tube: TubeSample | None) -> np.ndarray:
        """End-effector forces (R, m) at time t for joint angles q (R, n)."""
        m = self.signal_dim
        if self.force.kind == "none":
            return np.zeros((q.shape[0], m))
        x = self.kin.position(q) if self.force.kind == "worst_case" else np.zeros((q.shape[0], m))
        return self.force.sample(t, x, None if tube is None else np.asarray(tube.c))[1]

    def step(self, u: np.ndarray, dt: float, t: float, tube: TubeSample | None = None) -> None:
        """Advance every rollout by dt under torque ``u: (R, n)`` held constant (not clipped)."""
        u = np.asarray(u, dtype=float).reshape(self.rollouts, self.input_dim)
        self._record(u)
        h = float(dt) / self.substeps
        q, dq = self.q.copy(), self.dq.copy()
        for k in range(self.substeps):
            tk = t + k * h
            if self.integrator == "euler":
                dq += h * self.accelerations(q, dq, u, self._forces(tk, q, tube))
                q += h * dq
            else:
                q, dq = self._rk4(q, dq, u, tk, h, tube)
        self.q, self.dq = q, dq
        self._record_state()

    def _rk4(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray, t: float, h: float,
             tube: TubeSample | None) -> tuple[np.ndarray, np.ndarray]:
        """One classical RK4 step of all rollouts, (q, dq) (R, n) each."""
        def acc(qs: np.ndarray, vs: np.ndarray, ts: float) -> np.ndarray:
            return self.accelerations(qs, vs, u, self._forces(ts, qs, tube))

        a1 = acc(q, dq, t)
        q2, v2 = q + 0.5 * h * dq, dq + 0.5 * h * a1
        a2 = acc(q2, v2, t + 0.5 * h)
        q3, v3 = q + 0.5 * h * v2, dq + 0.5 * h * a2
        a3 = acc(q3, v3, t + 0.5 * h)
        q4, v4 = q + h * v3, dq + h * a3
        a4 = acc(q4, v4, t + h)
        return (q + h / 6.0 * (dq + 2 * v2 + 2 * v3 + v4),
                dq + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4))

    def _record(self, u: np.ndarray) -> None:
        """Note torque-limit violations of the command u (R, n)."""
        ratio = np.abs(u) / self._tau_bar
        log = self.log
        log.per_joint_tau_ratio = np.maximum(log.per_joint_tau_ratio, ratio.max(axis=0))
        log.max_tau_ratio = max(log.max_tau_ratio, float(ratio.max()))
        log.tau_violations += int(np.count_nonzero(ratio > 1.0 + 1e-12))
        log.steps += 1

    def _record_state(self) -> None:
        """Note joint speed and position limit violations after a step."""
        log = self.log
        speed = np.abs(self.dq)
        log.max_qdot = max(log.max_qdot, float(speed.max()))
        log.qdot_violations += int(np.count_nonzero(speed > self._qdot_bar))
        outside = (self.q < self.kin.q_lower) | (self.q > self.kin.q_upper)
        log.q_violations += int(np.count_nonzero(outside))

    def measure(self) -> Measurement:
        """x (R, m), v = J dq (R, m); extra ``q``, ``dq`` (R, n) and ``jacobian`` (R, m, n)."""
        x, jac = self.kin.position_jacobian(self.q)
        v = np.einsum("rij,rj->ri", jac, self.dq)
        return Measurement(x, v, {"q": self.q, "dq": self.dq, "jacobian": jac})

    def make_controller(self, controller_cfg: Mapping[str, Any] | None) -> Any:
        """The task-space tube controller (:mod:`arm_control`) from a ``controller:`` dict, over
        this arm's defaults."""
        from pinstt.systems.arm_control import ArmTubeController

        return ArmTubeController.from_config(controller_cfg, self, self.controller_defaults)


#: slack kept below the start where the velocity error would reach the funnel, as the point-mass
#: law's start fraction keeps (pinstt.tube.train.start_fraction)
START_SLACK = 1.2


def start_fraction(case: Any) -> float:
    """Largest e_x(0) = ||x0 - c(0)|| / r(0) for which an arm at rest at its start posture
    begins with its joint velocity error inside the funnel: |qdot_r,i(0)| <= Psi(e) vbar
    ||row_i of J^+(q0)|| < p_v,i, with START_SLACK to spare (the proof's initial_velocity check);
    capped at 0.9 (training's own share for the start)."""
    from pinstt.case.robots import load, robot

    declared = robot(case.system["model"])
    keys = declared.plant_keys or tuple(case.system)
    plant = load(declared.plant).from_config(
        {k: v for k, v in case.system.items() if k in keys}, {})
    ctl = plant.make_controller(case.controller)
    from pinstt.systems.arm_control import damped_pinv

    _, jac = plant.kin.position_jacobian(plant.q0)
    rows = np.linalg.norm(damped_pinv(jac, ctl.dls_damping)[0], axis=1)      # (n,)
    need = float(np.min(ctl.funnel.p_v / np.maximum(rows * ctl.vbar, 1e-300))) / START_SLACK
    if need >= ctl.psi.at_one:
        return 0.9
    return float(min(0.9, ctl.psi.constants().inverse(np.array(need))))
