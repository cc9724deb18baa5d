"""Planar two-link arm: the closed-form M, C, g against pinocchio, the plant and its controller."""

from __future__ import annotations

import numpy as np
import pytest

from pinstt.errors import ConfigError
from pinstt.control.loop import Plant, TubeSample
from pinstt.systems.two_link import (
    TwoLinkArm, TwoLinkKinematics, TwoLinkParams, coriolis_matrix, from_config, gravity_torque,
    mass_matrix)

ARM = TwoLinkParams.uniform((0.5, 0.4), (2.0, 1.0), (0.05, 0.03))


def pinocchio_model(p: TwoLinkParams, payload: float = 0.0):  # noqa: ANN201 - pinocchio Model
    """The same arm built with pinocchio's API: two RZ joints, gravity along -y."""
    pin = pytest.importorskip("pinocchio", reason="needs pinocchio (pip install pin)")
    model = pin.Model()
    parent, offset = 0, pin.SE3.Identity()
    for i in range(2):
        jid = model.addJoint(parent, pin.JointModelRZ(), offset, f"joint{i + 1}")
        inertia = np.diag([1e-4, p.inertias[i], p.inertias[i]])  # rod along x: Izz = m l^2 / 12
        model.appendBodyToJoint(jid, pin.Inertia(p.masses[i], np.array([p.com[i], 0, 0]),
                                                 inertia), pin.SE3.Identity())
        parent = jid
        offset = pin.SE3(np.eye(3), np.array([p.lengths[i], 0.0, 0.0]))
    if payload:
        model.appendBodyToJoint(2, pin.Inertia(payload, np.array([p.lengths[1], 0, 0]),
                                               np.zeros((3, 3))), pin.SE3.Identity())
    model.addFrame(pin.Frame("tip", 2, 0, offset, pin.FrameType.OP_FRAME))
    model.armature[:] = p.armature
    model.gravity.linear = np.array([0.0, -p.gravity, 0.0])
    return pin, model


@pytest.mark.arm
@pytest.mark.parametrize("payload", [0.0, 0.7])
def test_closed_form_dynamics_match_pinocchio(payload: float) -> None:
    """M, C, C qdot, g, the Jacobian and forward dynamics (ABA) agree at random states."""
    pin, model = pinocchio_model(ARM, payload)
    data = model.createData()
    true = ARM.with_payload(payload)
    kin = TwoLinkKinematics(ARM.lengths)
    rng = np.random.default_rng(7)
    for _ in range(50):
        q, dq, tau = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-20, 20, 2)
        m = pin.crba(model, data, q)
        np.testing.assert_allclose(mass_matrix(true, q)[0], np.triu(m) + np.triu(m, 1).T,
                                   atol=1e-12)
        np.testing.assert_allclose(coriolis_matrix(true, q, dq)[0],
                                   pin.computeCoriolisMatrix(model, data, q, dq), atol=1e-12)
        np.testing.assert_allclose(gravity_torque(true, q)[0],
                                   pin.computeGeneralizedGravity(model, data, q), atol=1e-12)
        c_dq = coriolis_matrix(true, q, dq)[0] @ dq
        np.testing.assert_allclose(c_dq + gravity_torque(true, q)[0],
                                   pin.nonLinearEffects(model, data, q, dq), atol=1e-12)
        fid = model.getFrameId("tip")
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        x, j = kin.position_jacobian(q)
        np.testing.assert_allclose(j[0], jac[:2], atol=1e-12)
        np.testing.assert_allclose(x[0], data.oMf[fid].translation[:2], atol=1e-12)
        plant = TwoLinkArm(ARM, q0=q, payload_mass=payload)
        # tau_cmd + g_nom reaches the joints (gravity compensation on the nominal model)
        qdd = plant.accelerations(q[None], dq[None], tau[None], np.zeros((1, 2)))[0]
        expected = pin.aba(model, data, q, dq, tau + gravity_torque(ARM, q)[0])
        np.testing.assert_allclose(qdd, expected, rtol=1e-10, atol=1e-10)


def test_end_force_and_damping_enter_through_the_jacobian() -> None:
    """A force f at the tip acts as J^T f; damping as -D qdot."""
    plant = TwoLinkArm(ARM, q0=np.array([0.3, 1.2]), damping=0.5)
    q, dq, f = np.array([[0.3, 1.2]]), np.array([[0.4, -0.2]]), np.array([[2.0, -1.0]])
    jac = plant.kin.position_jacobian(q)[1][0]
    base = plant.accelerations(q, dq, np.zeros((1, 2)), np.zeros((1, 2)))[0]
    pushed = plant.accelerations(q, dq, np.zeros((1, 2)), f)[0]
    np.testing.assert_allclose(mass_matrix(ARM, q)[0] @ (pushed - base), jac.T @ f[0],
                               atol=1e-12)
    still = TwoLinkArm(ARM, q0=np.array([0.3, 1.2]))
    undamped = still.accelerations(q, dq, np.zeros((1, 2)), np.zeros((1, 2)))[0]
    np.testing.assert_allclose(mass_matrix(ARM, q)[0] @ (undamped - base), 0.5 * dq[0],
                               atol=1e-12)


def test_inverse_kinematics_keeps_the_elbow_branch() -> None:
    kin = TwoLinkKinematics((0.5, 0.4))
    for x in ([0.6, 0.2], [-0.3, 0.5], [0.2, -0.4]):
        q = kin.inverse_kinematics(np.array(x))
        assert 0 < q[1] < np.pi
        np.testing.assert_allclose(kin.position(q)[0], x, atol=1e-12)
    with pytest.raises(ConfigError, match="reaches"):
        kin.inverse_kinematics(np.array([1.0, 0.0]))


def test_plant_protocol_and_a_tube_held_still() -> None:
    """The arm is a Plant; at rest its controller holds the tip in a still tube, within the
    torque bound, with an unknown payload."""
    plant = from_config({"model": "two_link", "initial_state": [0.5, 0.3]},
                        {"payload_mass": 0.3})
    assert isinstance(plant, Plant)
    ctl = plant.make_controller({})
    plant.reset(3)
    c = np.array([0.5, 0.3])
    worst = 0.0
    for k in range(2000):
        t = k * 1e-3
        tube = TubeSample(t, c, 0.05, np.zeros(2), 0.0)
        out = ctl(tube, plant.measure())
        assert np.all(np.abs(out.u) <= plant.input_limit + 1e-12)
        plant.step(out.u, 1e-3, t, tube)
        worst = max(worst, float(np.max(np.linalg.norm(plant.measure().x - c, axis=1))))
    assert worst < 0.05
    assert plant.describe()["violations"]["tau_violations"] == 0


def test_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match="system"):
        from_config({"model": "two_link", "initial_state": [0.5, 0.3], "wheels": 2})
    with pytest.raises(ConfigError, match="scenario"):
        from_config({"model": "two_link", "initial_state": [0.5, 0.3]}, {"payload_offset": 1})
