"""Franka arm plant (pinocchio) and its task-space tube controller."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="the arm tests need pinocchio (pip install pin)")

from pinstt.errors import ConfigError  # noqa: E402
from pinstt.control.loop import Plant, TubeSample  # noqa: E402
from pinstt.systems.franka import (  # noqa: E402
    SEQUENTIAL_REACH_TARGETS, TAU_BAR, FrankaArm, PandaKinematics, from_config, scenario_plant)
from pinstt.systems.franka_control import damped_pinv, stage1_check  # noqa: E402

pytestmark = pytest.mark.arm

START = SEQUENTIAL_REACH_TARGETS["S"][0]


@pytest.fixture(scope="module")
def payload_arm() -> FrankaArm:
    """Arm with an unmodelled 1 kg payload, a 3 N/axis random end force and joint friction."""
    return from_config({"initial_state": list(START)},
                       {"payload_mass": 1.0, "damping": 0.2, "disturbance": "random",
                        "bound": 3.0, "seed": 3})


def test_protocol_and_shapes() -> None:
    """The arm is a Plant; measurements have the documented shapes."""
    arm = scenario_plant("nominal", initial_state=list(START))
    assert isinstance(arm, Plant)
    arm.reset(2)
    meas = arm.measure()
    assert meas.x.shape == (2, 3) and meas.v.shape == (2, 3)
    assert meas.extra["q"].shape == (2, 7) and meas.extra["jacobian"].shape == (2, 3, 7)
    np.testing.assert_allclose(meas.x[0], START, atol=1e-6)


def test_acceleration_satisfies_rnea(payload_arm: FrankaArm) -> None:
    """M(q) qdd + C + g = tau_cmd + g_nom + J^T f - D qdot on the true model (RNEA, CRBA)."""
    arm, rng = payload_arm, np.random.default_rng(0)
    model, data = arm.true, arm.true.createData()
    for _ in range(5):
        q = arm.q0 + rng.uniform(-0.3, 0.3, 7)
        dq, tau, f = rng.normal(0, 0.5, 7), rng.uniform(-1, 1, 7) * TAU_BAR, rng.normal(0, 3, 3)
        qdd = arm.acceleration(0, q, dq, tau, f)
        jac = pin.computeFrameJacobian(model, data, q, arm.kin.frame_id,
                                       pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        applied = tau + arm.gravity_compensation(q) + jac.T @ f - arm.damping * dq
        np.testing.assert_allclose(pin.rnea(model, data, q, dq, qdd), applied, atol=1e-9)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_allclose(mass @ qdd + pin.nonLinearEffects(model, data, q, dq), applied,
                                   atol=1e-9)


def test_end_force_matches_pinocchio_fext() -> None:
    """J^T f equals ABA with the force applied as a spatial force on joint 7."""
    arm = from_config({"initial_state": list(START)}, {"disturbance": "random", "bound": 2.0})
    model, data = arm.true, arm.true.createData()
    q, dq, f = arm.q0, np.full(7, 0.1), np.array([1.0, -2.0, 0.5])
    frame = model.frames[arm.kin.frame_id]
    pin.forwardKinematics(model, data, q)
    rot = data.oMi[frame.parentJoint].rotation
    f_local = rot.T @ f
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[frame.parentJoint] = pin.Force(f_local, np.cross(frame.placement.translation, f_local))
    tau = arm.gravity_compensation(q)
    expected = pin.aba(model, data, q, dq, tau, pin.StdVec_Force(fext))
    np.testing.assert_allclose(arm.acceleration(0, q, dq, np.zeros(7), f), expected, atol=1e-9)


def test_step_integrates_forward_dynamics() -> None:
    """One semi-implicit Euler step: dq+ = dq + h qdd, q+ = q + h dq+."""
    arm = from_config({"initial_state": list(START)}, {"payload_mass": 0.5})
    arm.reset(1)
    tau = np.array([[1.0, -2.0, 0.5, 1.0, 0.2, -0.3, 0.1]])
    qdd = arm.acceleration(0, arm.q0, np.zeros(7), tau[0], np.zeros(3))
    arm.step(tau, 1e-3, 0.0)
    np.testing.assert_allclose(arm.dq[0], 1e-3 * qdd, rtol=1e-12)
    np.testing.assert_allclose(arm.q[0], arm.q0 + 1e-6 * qdd, rtol=1e-12)


def test_gravity_compensation_holds_nominal_but_not_payload() -> None:
    """Zero command: the nominal arm stays put; with the unmodelled payload it sags."""
    for name, moved in (("nominal", False), ("payload", True)):
        arm = scenario_plant(name, initial_state=list(START))
        arm.reset(1)
        x0 = arm.measure().x[0]
        for k in range(100):
            arm.step(np.zeros((1, 7)), 0.005, 0.005 * k)
        drift = np.linalg.norm(arm.measure().x[0] - x0)
        if moved:
            assert drift > 0.02
        else:
            assert drift < 1e-9 and np.abs(arm.dq).max() < 1e-9


def test_rk4_agrees_with_euler() -> None:
    """Both integrators give the same short free fall under the payload (to integration error)."""
    ends = []
    for integ in ("euler", "rk4"):
        arm = from_config({"initial_state": list(START), "integrator": integ, "substeps": 5},
                          {"payload_mass": 1.0})
        arm.reset(1)
        for k in range(20):
            arm.step(np.zeros((1, 7)), 0.01, 0.01 * k)
        ends.append(arm.q[0].copy())
    np.testing.assert_allclose(ends[0], ends[1], atol=2e-3)


def test_missing_pinocchio_is_a_config_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without pinocchio the arm says what to install instead of raising ImportError."""
    monkeypatch.setitem(sys.modules, "pinocchio", None)
    with pytest.raises(ConfigError, match="pip install"):
        scenario_plant("nominal")


def test_config_errors() -> None:
    """Typos, a position-rate disturbance and a wrong model name are refused clearly."""
    with pytest.raises(ConfigError, match="payload_mas"):
        from_config({}, {"payload_mas": 1.0})
    with pytest.raises(ConfigError, match="position_bound"):
        from_config({}, {"disturbance": "random", "bound": 1.0, "position_bound": 0.1})
    with pytest.raises(ConfigError, match="system.model"):
        from_config({"model": "quadrotor"})
    with pytest.raises(ConfigError, match="inverse kinematics"):
        from_config({"initial_state": [2.0, 0.0, 0.5]})
    with pytest.raises(ConfigError, match="torque_limit"):
        from_config({"torque_limit": [1.0] * 6})
    with pytest.raises(ConfigError, match="controller"):
        scenario_plant("nominal").make_controller({"v_bar": 0.5, "gain": 1})


def _assert_reachable(balls: list[tuple[tuple[float, ...], float]]) -> None:
    """Each ball's centre and extreme points have IK solutions 0.5 rad inside the FR3 limits."""
    kin = PandaKinematics()
    q_s = kin.inverse_kinematics(np.asarray(START))
    for centre, radius in balls:
        for d in np.vstack([np.zeros(3), np.eye(3), -np.eye(3)]):
            q = kin.inverse_kinematics(np.asarray(centre) + radius * d, q_s)
            assert np.all(q > kin.q_lower + 0.5) and np.all(q < kin.q_upper - 0.5)


def test_targets_reachable_inside_joint_limits() -> None:
    """The module's sequential-reach balls are reachable with joint-limit margin."""
    _assert_reachable(list(SEQUENTIAL_REACH_TARGETS.values()))


def test_spec_regions_reachable() -> None:
    """Every ball region of specs/franka.stl is reachable with joint-limit margin."""
    spec_path = Path(__file__).resolve().parents[1] / "specs" / "franka.stl"
    if not spec_path.is_file():
        pytest.skip("specs/franka.stl not written yet")
    from pinstt.stl import ir
    from pinstt.stl.parser import parse_file

    balls = [(s.center, s.radius) for _, shape in parse_file(spec_path).regions
             for s in ir.shapes_of(shape) if isinstance(s, ir.Ball)]
    assert balls
    _assert_reachable(balls)


def test_torque_bounded_by_construction() -> None:
    """Huge velocity errors and far-off positions still give |tau| <= taubar."""
    arm = scenario_plant("nominal", initial_state=list(START))
    arm.reset(4)
    ctl = arm.make_controller({})
    arm.dq = np.random.default_rng(1).normal(0, 50, (4, 7))
    tube = TubeSample(0.0, np.asarray(START) + 0.5, 0.01, np.zeros(3), 0.0)
    out = ctl(tube, arm.measure())
    assert np.all(np.abs(out.u) <= TAU_BAR) and out.u.shape == (4, 7)
    assert np.max(np.abs(out.u) / TAU_BAR) > 0.99
    assert out.v_ref.shape == (4, 3) and out.gamma.shape == (7,)


def test_damped_pinv_is_right_inverse_away_from_singularity() -> None:
    """J J^+ -> I as lambda -> 0 for a well-conditioned Jacobian."""
    kin = PandaKinematics()
    _, jac = kin.position_jacobian(kin.inverse_kinematics(np.asarray(START)))
    np.testing.assert_allclose(jac[0] @ damped_pinv(jac, 1e-6)[0], np.eye(3), atol=1e-8)


def _circle(t: float, radius: float, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre (3,) and velocity (3,) of a vertical circle through the start point."""
    c = np.asarray(START) + radius * np.array([0.0, np.cos(omega * t) - 1.0, np.sin(omega * t)])
    dc = radius * omega * np.array([0.0, -np.sin(omega * t), np.cos(omega * t)])
    return c, dc


@pytest.mark.parametrize("scenario", ["nominal", "payload", "disturbance"])
def test_controller_keeps_end_effector_in_moving_tube(scenario: str) -> None:
    """1 kHz loop, 8 s on a 8 cm circle (5 cm/s) in a 3 cm tube: inside, |tau| <= taubar."""
    arm = scenario_plant(scenario, initial_state=list(START))
    arm.reset(1)
    ctl = arm.make_controller({})
    dt, r, worst = 1e-3, 0.03, 0.0
    for k in range(8000):
        t = k * dt
        c, dc = _circle(t, 0.08, 0.6)
        tube = TubeSample(t, c, r, dc, 0.0)
        meas = arm.measure()
        worst = max(worst, float(np.linalg.norm(meas.x[0] - c)) / r)
        out = ctl(tube, meas)
        assert np.all(np.abs(out.u) <= TAU_BAR)
        assert np.all(np.abs(out.e_v) < out.gamma)
        arm.step(out.u, dt, t, tube)
    log = arm.log
    assert worst < 0.8, worst
    assert log.tau_violations == 0 and log.max_tau_ratio <= 1.0
    assert log.qdot_violations == 0 and log.q_violations == 0


def test_stage1_feasibility_rejects_paper_speeds() -> None:
    """The arm's worst-direction task speed cannot back L_c = 1.5 m/s; 0.25 m/s passes."""
    arm = scenario_plant("nominal", initial_state=list(START))
    ctl = arm.make_controller({})
    jac = np.concatenate([arm.kin.position_jacobian(arm.kin.inverse_kinematics(np.asarray(c)))[1]
                          for c, _ in SEQUENTIAL_REACH_TARGETS.values()])
    assert stage1_check(ctl, jac, 0.25, 0.05).passed
    assert not stage1_check(ctl, jac, 1.5, 0.5).passed
