"""Franka FR3 / Panda 7-DOF arm: pinocchio model, gravity-compensated torque plant, scenarios.

The arm is torque controlled as through the FR3's torque interface: the robot adds gravity
compensation ``g_nom(q)`` computed on its *nominal* model, so the torque that reaches the
joints is ``tau_cmd + g_nom(q) + J(q)^T f_ext - D qdot``, integrated on the *true* model with
pinocchio's articulated-body algorithm (ABA). The true model may carry an unmodelled payload.
The torque command is never clipped: any ``|tau_cmd_i| > taubar_i`` is recorded instead.

Shapes: ``R`` rollouts, 7 joints; ``q, qdot, tau: (R, 7)``, end-effector ``x: (R, 3)``.
pinocchio is imported lazily (only when a model is built), so importing this module is cheap.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from pinstt.control import params
from pinstt.errors import ConfigError
from pinstt.systems import arm
from pinstt.systems.arm import TorqueArm
from pinstt.systems.disturbance import Disturbance, disturbance_from_config
from pinstt.systems.franka_control import DEFAULTS

N_JOINTS = 7
TAU_BAR = np.array([10.0, 10.0, 10.0, 10.0, 5.0, 5.0, 2.0])
QDOT_BAR = 2.5
#: The Panda's "ready" posture (example-robot-data SRDF state "default").
Q_READY = np.array([0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398])
#: FR3 joint position limits (Franka's datasheet); tighter than the Panda's on joints 1, 5, 6.
FR3_Q_LOWER = np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159])
FR3_Q_UPPER = np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159])
#: Reflected rotor inertia per joint (kg m^2), as in MuJoCo Menagerie's FR3 model.
DEFAULT_ARMATURE = 0.1
#: Task-space balls (centre (3,) m, radius m) of the paper's sequential reach task (Sec. 5.3),
#: as in specs/franka.stl. Checked: every ball's centre and its six extreme points have IK
#: solutions >= 0.59 rad inside the FR3 joint limits, smallest Jacobian singular value >= 0.27 m.
SEQUENTIAL_REACH_TARGETS: dict[str, tuple[tuple[float, float, float], float]] = {
    "S": ((0.30, 0.00, 0.50), 0.08),
    "T1": ((0.45, 0.25, 0.45), 0.08),
    "T2": ((0.55, -0.10, 0.35), 0.08),
    "T3": ((0.45, -0.30, 0.50), 0.08),
}
EE_FRAME = "panda_hand_tcp"
FLANGE_FRAME = "panda_link8"
_FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
_URDF_REL = Path("share/example-robot-data/robots/panda_description/urdf/panda.urdf")


def import_pinocchio() -> ModuleType:
    """Import pinocchio, or raise ConfigError saying how to install it."""
    try:
        import pinocchio
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ConfigError(
            "the franka case needs the rigid-body dynamics engine pinocchio and the Panda "
            "model from example-robot-data: pip install 'pinstt[arm]' "
            "(i.e. pip install pin example-robot-data)") from exc
    return pinocchio


def panda_urdf_path() -> Path:
    """Path of the Panda URDF shipped by example-robot-data; ConfigError if absent."""
    candidates: list[Path] = []
    try:  # older example-robot-data releases ship a Python module
        import example_robot_data  # type: ignore[import-not-found]

        getter = getattr(example_robot_data, "getModelPath", None)
        if getter is not None:
            candidates.append(Path(getter("panda_description/urdf/panda.urdf"))
                              / "panda_description/urdf/panda.urdf")
    except Exception:  # noqa: BLE001 - any failure just means "look elsewhere"
        pass
    prefixes = [Path(sys.prefix)] + [Path(p) / "cmeel.prefix" for p in sys.path if p]
    candidates += [p / _URDF_REL for p in prefixes]
    for path in candidates:
        if path.is_file():
            return path
    raise ConfigError("the Panda URDF of example-robot-data was not found; install it with "
                      "pip install example-robot-data (the franka case needs it)")


def load_panda_model(armature: float | np.ndarray = DEFAULT_ARMATURE) -> Any:
    """The 7-joint Panda arm as a pinocchio Model (fingers locked closed, hand kept rigid)."""
    pin = import_pinocchio()
    full = pin.buildModelFromUrdf(str(panda_urdf_path()))
    locked = [full.getJointId(name) for name in _FINGERS]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    if model.nq != N_JOINTS or model.nv != N_JOINTS:
        raise ConfigError(f"unexpected Panda model: nq={model.nq}, nv={model.nv} (expected 7)")
    model.armature[:] = np.broadcast_to(np.asarray(armature, dtype=float), (N_JOINTS,))
    return model


def add_payload(model: Any, mass: float, offset: np.ndarray | None = None) -> Any:
    """Copy of ``model`` with a point mass at ``offset: (3,)`` in the flange frame."""
    pin = import_pinocchio()
    out = model.copy()
    if mass <= 0.0:
        return out
    flange = out.frames[out.getFrameId(FLANGE_FRAME)]
    joint = flange.parentJoint
    local = np.zeros(3) if offset is None else np.asarray(offset, dtype=float)
    point = flange.placement.act(local)  # flange frame -> parent joint frame
    out.inertias[joint] = out.inertias[joint] + pin.Inertia(float(mass), point, np.zeros((3, 3)))
    return out


class PandaKinematics:
    """Forward kinematics and the end-effector position Jacobian on the nominal model."""

    def __init__(self, model: Any | None = None, frame: str = EE_FRAME) -> None:
        self.pin = import_pinocchio()
        self.model = load_panda_model() if model is None else model
        self.data = self.model.createData()
        self.frame_id = self.model.getFrameId(frame)
        self.q_lower = np.maximum(self.model.lowerPositionLimit, FR3_Q_LOWER)
        self.q_upper = np.minimum(self.model.upperPositionLimit, FR3_Q_UPPER)

    def position(self, q: np.ndarray) -> np.ndarray:
        """End-effector positions ``(R, 3)`` for joint angles ``q: (R, 7)`` or ``(7,)``."""
        q2 = np.atleast_2d(q)
        out = np.empty((q2.shape[0], 3))
        for b, qb in enumerate(q2):
            self.pin.framesForwardKinematics(self.model, self.data, qb)
            out[b] = self.data.oMf[self.frame_id].translation
        return out

    def position_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x: (R, 3), J: (R, 3, 7))``: positions and world-frame linear Jacobians."""
        q2 = np.atleast_2d(q)
        x = np.empty((q2.shape[0], 3))
        jac = np.empty((q2.shape[0], 3, N_JOINTS))
        rf = self.pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for b, qb in enumerate(q2):
            jac[b] = self.pin.computeFrameJacobian(self.model, self.data, qb, self.frame_id, rf)[:3]
            self.pin.updateFramePlacement(self.model, self.data, self.frame_id)
            x[b] = self.data.oMf[self.frame_id].translation
        return x, jac

    def inverse_kinematics(self, x: np.ndarray, q_init: np.ndarray = Q_READY, *,
                           q_rest: np.ndarray | None = None, margin: float = 0.1,
                           tol: float = 1e-6, iters: int = 500) -> np.ndarray:
        """Joint angles (7,) putting the end-effector at ``x: (3,)``, within the joint limits
        shrunk by ``margin`` rad, staying near ``q_rest`` (default q_init) in the nullspace.

        Raises ConfigError if ``x`` is not reached to ``tol`` metres.
        """
        target = np.asarray(x, dtype=float).reshape(3)
        q = np.asarray(q_init, dtype=float).reshape(N_JOINTS).copy()
        rest = q.copy() if q_rest is None else np.asarray(q_rest, dtype=float).reshape(N_JOINTS)
        lo, hi = self.q_lower + margin, self.q_upper - margin
        err = np.inf
        for _ in range(iters):
            xq, jac = self.position_jacobian(q)
            e = target - xq[0]
            err = float(np.linalg.norm(e))
            if err < tol:
                return q
            j = jac[0]
            jpinv = j.T @ np.linalg.inv(j @ j.T + 1e-4 * np.eye(3))
            null = np.eye(N_JOINTS) - np.linalg.pinv(j) @ j
            q = np.clip(q + jpinv @ e + 0.1 * null @ (rest - q), lo, hi)
        raise ConfigError(f"inverse kinematics: end-effector position {target.tolist()} not "
                          f"reached within the joint limits (residual {err:.3g} m)")


ARM_SCENARIO_KEYS = {"payload_mass", "payload_offset", "damping"}
SYSTEM_KEYS = {"model", "initial_state", "initial_joints", "substeps", "integrator", "armature",
               "torque_limit", "velocity_limit", "workspace", "disturbance_bound",
               # the model class of the tracking proof (pinstt.systems.franka_proof)
               "payload_mass", "payload_offset", "damping"}

#: The three scenarios of the paper's Sec. 5.3, as ``scenarios.<name>:`` config dicts. The
#: force ``bound`` is per axis (N) like every other disturbance, so ||f|| <= sqrt(3) bound.
SCENARIOS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "payload": {"payload_mass": 1.0, "payload_offset": [0.0, 0.0, 0.05]},
    "disturbance": {"disturbance": "random", "bound": 3.0, "seed": 0},
}


def split_scenario(cfg: Mapping[str, Any] | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(arm part, disturbance part)`` of a ``scenarios.<name>:`` dict, unknown keys refused."""
    return arm.split_scenario(cfg, ARM_SCENARIO_KEYS)


class FrankaArm(TorqueArm):
    """Torque-controlled 7-DOF arm (Plant protocol): x = end-effector position, u = torque.

    Parameters
    ----------
    q0: (7,) initial joint angles; default: IK of ``x0`` if given, else :data:`Q_READY`.
    x0: (3,) initial end-effector position (solved by IK from the ready posture).
    payload_mass, payload_offset: unmodelled point mass (kg) at (3,) in the flange frame; the
        true model has it, the robot's gravity compensation does not.
    damping: unmodelled viscous joint friction (N m s / rad).
    force: end-effector force disturbance (N, a 3-D :class:`Disturbance`; default none).
    substeps: integration substeps per control step ``dt``.
    integrator: ``"euler"`` (semi-implicit) or ``"rk4"``; gravity compensation and the force
        are re-evaluated at every substep (the robot side runs faster than the controller).
    armature: reflected rotor inertia per joint (kg m^2), in both the true and nominal model.
    torque_limit, velocity_limit: (7,) bounds taubar (N m) and qdot_bar (rad/s) the controller
        must respect (default the paper's FR3 values); never enforced by clipping, only logged.
    name: scenario name, for descriptions.
    """

    signal_dim = 3
    input_dim = N_JOINTS
    groups = 1
    controller_label = "franka task-space two-stage"
    controller_defaults = DEFAULTS

    def __init__(self, *, q0: np.ndarray | None = None, x0: np.ndarray | None = None,
                 payload_mass: float = 0.0, payload_offset: Any = (0.0, 0.0, 0.05),
                 damping: float = 0.0, force: Disturbance | None = None, substeps: int = 1,
                 integrator: str = "euler", armature: float | np.ndarray = DEFAULT_ARMATURE,
                 torque_limit: Any = TAU_BAR, velocity_limit: Any = QDOT_BAR,
                 name: str = "nominal") -> None:
        """Load the models, solve the start posture; call :meth:`reset` before stepping."""
        self.pin = import_pinocchio()
        self._set_limits(torque_limit, velocity_limit, integrator, substeps)
        if not (payload_mass >= 0 and damping >= 0):
            raise ConfigError("scenario.payload_mass and scenario.damping must be >= 0")
        offset = np.asarray(payload_offset, dtype=float)
        if offset.shape != (3,):
            raise ConfigError(f"scenario.payload_offset: expected 3 numbers, "
                              f"got {payload_offset!r}")
        self.name = name
        self.payload_mass, self.payload_offset = float(payload_mass), offset
        self.damping = float(damping)
        self.force = force if force is not None else Disturbance(3)
        if self.force.dim != 3:
            raise ConfigError("scenario: the end-effector force disturbance must be 3-D")
        self.nominal = load_panda_model(armature)
        self.true = add_payload(self.nominal, self.payload_mass, offset)
        self.kin = PandaKinematics(self.nominal)
        if q0 is None:
            q0 = Q_READY if x0 is None else self.kin.inverse_kinematics(np.asarray(x0), Q_READY)
        self.q0 = np.asarray(q0, dtype=float).reshape(N_JOINTS)
        self._nom_data = self.nominal.createData()
        self.reset(1)

    def _new_rollouts(self, rollouts: int) -> None:
        """One pinocchio Data of the true model per rollout."""
        self._data = [self.true.createData() for _ in range(rollouts)]

    def gravity_compensation(self, q: np.ndarray) -> np.ndarray:
        """Robot-side g_nom(q): (7,) on the nominal model (no payload) for q: (7,)."""
        return self.pin.computeGeneralizedGravity(self.nominal, self._nom_data, q).copy()

    def _force_torque(self, b: int, q: np.ndarray, f: np.ndarray) -> np.ndarray:
        """J(q)^T f: (7,) joint torque of force ``f: (3,)`` at the end-effector of rollout b."""
        if not np.any(f):
            return np.zeros(N_JOINTS)
        jac = self.pin.computeFrameJacobian(self.true, self._data[b], q, self.kin.frame_id,
                                            self.pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return jac[:3].T @ f

    def acceleration(self, b: int, q: np.ndarray, dq: np.ndarray, tau_cmd: np.ndarray,
                     f: np.ndarray) -> np.ndarray:
        """Joint acceleration (7,) of rollout b: ABA on the true model with the torque
        ``tau_cmd + g_nom(q) + J^T f - D dq`` (command (7,), end-effector force f (3,))."""
        tau = tau_cmd + self.gravity_compensation(q) + self._force_torque(b, q, f)
        if self.damping:
            tau = tau - self.damping * dq
        return self.pin.aba(self.true, self._data[b], q, dq, tau).copy()

    def accelerations(self, q: np.ndarray, dq: np.ndarray, tau_cmd: np.ndarray,
                      f: np.ndarray) -> np.ndarray:
        """Joint accelerations (R, 7): :meth:`acceleration` of every rollout."""
        return np.stack([self.acceleration(b, q[b], dq[b], tau_cmd[b], f[b])
                         for b in range(self.rollouts)])

    def describe(self) -> dict[str, Any]:
        """JSON-able model, limits, scenario, and the limit violations seen so far."""
        return {"model": "franka",
                "urdf": "example-robot-data panda (7 arm joints, fingers locked)",
                "end_effector": EE_FRAME, "signal_dim": 3, "input_dim": N_JOINTS,
                "input_limit": self._tau_bar.tolist(), "velocity_limit": self._qdot_bar.tolist(),
                "joint_lower": self.kin.q_lower.tolist(), "joint_upper": self.kin.q_upper.tolist(),
                "armature": self.nominal.armature.tolist(), "initial_joints": self.q0.tolist(),
                "integrator": self.integrator, "substeps": self.substeps,
                "gravity_compensation": "nominal model (payload not included)",
                "scenario": {"name": self.name, "payload_mass": self.payload_mass,
                             "payload_offset": self.payload_offset.tolist(),
                             "damping": self.damping, "force": self.force.describe()},
                "violations": self.log.as_dict()}


def from_config(system_cfg: Mapping[str, Any],
                scenario_cfg: Mapping[str, Any] | None = None, name: str = "nominal") -> FrankaArm:
    """The arm from ``system:`` (keys SYSTEM_KEYS) and one ``scenarios.<name>:`` dict.

    ``system.initial_state`` is the (3,) end-effector start (solved by IK) and
    ``system.initial_joints`` a (7,) posture (takes precedence); ``scenario`` holds the force
    disturbance keys of :mod:`disturbance` (N per axis at the end-effector) and
    ``payload_mass``, ``payload_offset``, ``damping``. ``workspace`` and ``disturbance_bound``
    are read by other stages and ignored here.
    """
    params.check_keys(system_cfg, SYSTEM_KEYS, "system")
    if system_cfg.get("model", "franka") != "franka":
        raise ConfigError(f"system.model: expected 'franka', got {system_cfg.get('model')!r}")
    arm, dist = split_scenario(scenario_cfg)
    q0 = x0 = None
    if "initial_joints" in system_cfg:
        q0 = params.vector(system_cfg, "initial_joints", N_JOINTS, "system")
    elif "initial_state" in system_cfg:
        x0 = params.vector(system_cfg, "initial_state", 3, "system")
    kwargs: dict[str, Any] = {}
    if "payload_mass" in arm:
        kwargs["payload_mass"] = params.number(arm, "payload_mass", "scenario", nonnegative=True)
    if "payload_offset" in arm:
        kwargs["payload_offset"] = params.vector(arm, "payload_offset", 3, "scenario")
    if "damping" in arm:
        kwargs["damping"] = params.number(arm, "damping", "scenario", nonnegative=True)
    for key in ("torque_limit", "velocity_limit"):
        if key in system_cfg:
            kwargs[key] = params.vector(system_cfg, key, N_JOINTS, "system", positive=True)
    if "armature" in system_cfg:
        kwargs["armature"] = params.vector(system_cfg, "armature", N_JOINTS, "system",
                                           nonnegative=True)
    return FrankaArm(q0=q0, x0=x0, force=disturbance_from_config(dist, 3),
                     substeps=system_cfg.get("substeps", 1),
                     integrator=system_cfg.get("integrator", "euler"), name=name, **kwargs)


def scenario_plant(name: str = "nominal", **system: Any) -> FrankaArm:
    """The arm in one of :data:`SCENARIOS` (``system`` keys as in :func:`from_config`)."""
    if name not in SCENARIOS:
        raise ConfigError(f"unknown franka scenario {name!r}; expected one of {sorted(SCENARIOS)}")
    return from_config(system, SCENARIOS[name], name=name)
