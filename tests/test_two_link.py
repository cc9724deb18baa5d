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


# --- the tracking proof (pinstt.systems.two_link_proof) ------------------------------------------

def test_enclosures_hold_the_closed_form_values() -> None:
    """M, M^-1, C qdot, the payload's gravity and J at random points of random cells (any payload
    mass of the range) lie in the enclosures."""
    from pinstt.systems import two_link_proof as tp

    rng = np.random.default_rng(3)
    lo = np.stack([rng.uniform(-3, 3, 40), rng.uniform(0.2, 2.8, 40)], axis=1)
    hi = lo + rng.uniform(0.0, 0.3, (40, 2))
    qd_bar = np.array([1.2, 0.9])
    enc = tp.enclose(ARM, lo, hi, qd_bar, (0.0, 0.5))
    kin = TwoLinkKinematics(ARM.lengths)
    for _ in range(20):
        q = lo + rng.random((40, 2)) * (hi - lo)
        dq = rng.uniform(-1, 1, (40, 2)) * qd_bar
        mp = rng.uniform(0.0, 0.5)
        true = ARM.with_payload(mp)
        m = mass_matrix(true, q)
        assert np.all(np.abs(m - enc.mass[0]) <= enc.mass[1] + 1e-12)
        assert np.all(np.abs(np.linalg.inv(m) - enc.mass_inv[0]) <= enc.mass_inv[1] + 1e-12)
        cq = np.abs(np.einsum("rij,rj->ri", coriolis_matrix(true, q, dq), dq))
        assert np.all(cq <= enc.coriolis[1] + 1e-12)
        pay = gravity_torque(true, q) - gravity_torque(ARM, q)
        assert np.all(np.abs(pay - enc.payload_gravity[0]) <= enc.payload_gravity[1] + 1e-9)
        _, jac = kin.position_jacobian(q)
        c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
        turned = np.einsum("rji,rjk->rik", np.stack([np.stack([c1, -s1], 1),
                                                     np.stack([s1, c1], 1)], 1), jac)
        assert np.all(np.abs(turned - enc.jac[0]) <= enc.jac[1] + 1e-12)
        assert np.all(np.linalg.eigvalsh(m)[:, 0] >= enc.eig[0] - 1e-12)


def test_joint_cells_contain_the_inverse_kinematics_of_the_tube() -> None:
    """Every tip within r of the box of centres has its branch's joint angles in the cell."""
    from pinstt.systems import two_link_proof as tp

    rng = np.random.default_rng(5)
    kin = TwoLinkKinematics((0.5, 0.4))
    c_lo = rng.uniform(-0.5, 0.5, (30, 2))
    c_lo[:, 1] = np.abs(c_lo[:, 1]) + 0.2
    c_hi = c_lo + 0.02
    radius = np.full(30, 0.05)
    rho_lo, rho_hi, b_lo, b_hi = tp.tube_reach(c_lo, c_hi, radius)
    lo, hi = tp.joint_cells((kin.l1, kin.l2), rho_lo, rho_hi, b_lo, b_hi)
    for _ in range(50):
        d = rng.normal(size=(30, 2))
        d *= (rng.random(30) * 0.05 / np.linalg.norm(d, axis=1))[:, None]
        x = c_lo + rng.random((30, 2)) * (c_hi - c_lo) + d
        for k in range(30):
            if not 0.1 < np.linalg.norm(x[k]) < 0.9:
                continue
            q = kin.inverse_kinematics(x[k])
            q1 = q[0] + 2 * np.pi * np.round((0.5 * (lo[k, 0] + hi[k, 0]) - q[0]) / (2 * np.pi))
            assert lo[k, 0] <= q1 <= hi[k, 0] and lo[k, 1] <= q[1] <= hi[k, 1]


ARM_SPEC = "signal x, y\nhorizon 2\nregion S = ball([{x}, {y}], 0.2)\nspec G[0,2] S\n"
ARM_CASE = """spec: arm.stl
system: {{model: two_link, initial_state: [{x}, {y}], payload_mass: {payload},
          disturbance_bound: 0.5}}
tube: {{L_c: 0.05, L_r: 0.01, r_min: 0.04, grid_spacing: 0.05}}
simulation: {{dt: 0.00025}}
"""


def _still_tube(c: tuple[float, float], r: float):  # noqa: ANN202 - TubeNet
    import math

    import torch

    from pinstt.tube.network import TubeNet

    net = TubeNet(2, 2.0, width=4, depth=1, activation="tanh", r_floor=0.0, c_offset=list(c),
                  c_scale=[1.0, 1.0], r_scale=1.0).double()
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.head.bias[2] = math.log(math.expm1(r))
    return net


def _verify(tmp_path, c: tuple[float, float], r: float, payload: float = 0.2):  # noqa: ANN001, ANN202
    from pinstt.case.config import load_case
    from pinstt.stl import parse_file
    from pinstt.certify.verify import verify_tube

    (tmp_path / "arm.stl").write_text(ARM_SPEC.format(x=c[0], y=c[1]))
    (tmp_path / "arm.yaml").write_text(ARM_CASE.format(x=c[0], y=c[1], payload=payload))
    case = load_case(tmp_path / "arm.yaml")
    v = verify_tube(_still_tube(c, r), parse_file(case.spec_path), case)
    return v, {c.name: c for c in v.checks if c.part == "tracking"}


def test_the_proof_goes_through_where_the_per_joint_condition_holds(tmp_path) -> None:  # noqa: ANN001
    """With the arm's default limits and a tube inside its reach, tracking is PROVEN."""
    v, checks = _verify(tmp_path, (0.5, 0.45), 0.06)
    assert v.passed and v.tracking_proven, {k: c.margin for k, c in checks.items()}
    assert set(checks) == {"joint_speed", "initial_velocity", "joint_box", "stage1", "feas2",
                           "sampled_data"}
    assert all(c.margin > 0 for c in checks.values())
    assert checks["feas2"].detail["coupling_witness"]["margin"] > 0


def test_a_tube_beyond_the_reach_is_not_proven_with_its_shortfall(tmp_path) -> None:  # noqa: ANN001
    """A tube reaching past l1 + l2 = 0.9 m fails joint_box by how far it reaches beyond."""
    from pinstt.certify.certificate import tracking_verdict

    v, checks = _verify(tmp_path, (0.0, 0.85), 0.08)
    assert not v.tracking_proven
    assert not checks["joint_box"].passed
    assert checks["joint_box"].margin < -0.02
    assert "joint_box short by" in tracking_verdict(v)["reason"]


def test_an_unknown_payload_too_heavy_breaks_feas2(tmp_path) -> None:  # noqa: ANN001
    v, checks = _verify(tmp_path, (0.5, 0.45), 0.06, payload=8.0)
    assert not v.tracking_proven and not checks["feas2"].passed
    assert max(checks["feas2"].detail["payload_gravity_bound"]) > 10.0


def test_the_c_controller_inverts_the_planar_arms_2x2_and_refuses_other_task_dims() -> None:
    """The generated C law inverts J J^T in closed form for a 2-D task space (2 x 2, no 3 x 3
    cofactors); a task space that is neither 2-D nor 3-D is refused, not miscompiled."""
    from pinstt.ccode.law import arm_law
    from pinstt.ccode.source import controller_sources
    from pinstt.errors import ArtifactError

    plant = from_config({"model": "two_link", "initial_state": [0.5, 0.3]})
    net = _still_tube((0.5, 0.3), 0.05).params()
    _, source = controller_sources(net, plant.make_controller({}),
                                   {"float32_error_bound": 0.0, "pinstt_version": "0"})
    assert "double a[2][2], inv[2][2]" in source and "a[2][2] -" not in source
    with pytest.raises(ArtifactError, match="2-D or 3-D task space; this tube's is 4-D"):
        arm_law(plant.make_controller({}), 4)
