"""Sound enclosures of the arm's dynamics over joint cells (pinstt.systems.franka_bounds) and the
arm's tracking part of the certificate (pinstt.systems.franka_proof)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio", reason="the arm tests need pinocchio (pip install pin)")

from pinstt.systems import franka_bounds as fb  # noqa: E402
from pinstt.systems.franka import (FR3_Q_LOWER, FR3_Q_UPPER, add_payload,  # noqa: E402
                                   load_panda_model)

pytestmark = pytest.mark.arm
QD_BAR = 2.3


@pytest.fixture(scope="module")
def model():
    return load_panda_model()


def _random_cells(rng, n, half):
    mid = rng.uniform(FR3_Q_LOWER + half, FR3_Q_UPPER - half, size=(n, 7))
    return mid - half, mid + half


def test_pinocchio_values_lie_in_the_enclosures(model) -> None:
    rng = np.random.default_rng(1)
    arm = fb.arm_model(model, payload_mass=(0.0, 1.5))
    lo, hi = _random_cells(rng, 12, 0.05)
    enc = fb.enclose(arm, lo, hi, QD_BAR)
    data = model.createData()
    fid = model.getFrameId("panda_hand_tcp")
    for k in range(enc.cells):
        for _ in range(8):
            q = lo[k] + rng.random(7) * (hi[k] - lo[k])
            q[0] = rng.uniform(FR3_Q_LOWER[0], FR3_Q_UPPER[0])   # nothing depends on q1
            qd = rng.uniform(-QD_BAR, QD_BAR, 7)
            true = add_payload(model, float(rng.uniform(0.0, 1.5)))
            td = true.createData()
            m = pin.crba(true, td, q)
            m = np.triu(m) + np.triu(m, 1).T
            tol = 1e-10
            assert np.all(np.abs(m - enc.mass[0][k]) <= enc.mass[1][k] + tol)
            g_true = pin.computeGeneralizedGravity(true, td, q)
            cq = pin.rnea(true, td, q, qd, np.zeros(7)) - g_true
            assert np.all(np.abs(cq) <= enc.coriolis[1][k] + tol)
            g = pin.computeGeneralizedGravity(model, data, q)
            assert np.all(np.abs(g - enc.gravity[0][k]) <= enc.gravity[1][k] + tol)
            assert np.all(np.abs(g_true - g - enc.payload_gravity[0][k])
                          <= enc.payload_gravity[1][k] + tol)
            jac = pin.computeFrameJacobian(model, data, q, fid,
                                           pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
            c1, s1 = math.cos(q[0]), math.sin(q[0])
            rot = np.array([[c1, -s1, 0.0], [s1, c1, 0.0], [0.0, 0.0, 1.0]])
            assert np.all(np.abs(rot.T @ jac - enc.jac[0][k]) <= enc.jac[1][k] + tol)
            ev = np.linalg.eigvalsh(m)
            assert enc.eig[0][k] <= ev[0] + tol and ev[-1] <= enc.eig[1][k] + tol
            if np.isfinite(enc.mass_inv[1][k]).all():
                assert np.all(np.abs(np.linalg.inv(m) - enc.mass_inv[0][k])
                              <= enc.mass_inv[1][k] + 1e-8)


def test_inverse_is_enclosed_on_small_cells(model) -> None:
    rng = np.random.default_rng(2)
    arm = fb.arm_model(model)
    lo, hi = _random_cells(rng, 6, 0.002)
    enc = fb.enclose(arm, lo, hi, QD_BAR)
    assert np.all(enc.inv_rho < 1)
    data = model.createData()
    for k in range(enc.cells):
        q = lo[k] + rng.random(7) * (hi[k] - lo[k])
        m = pin.crba(model, data, q)
        a = np.linalg.inv(np.triu(m) + np.triu(m, 1).T)
        assert np.all(np.abs(a - enc.mass_inv[0][k]) <= enc.mass_inv[1][k] + 1e-9)


def test_enclosures_shrink_with_the_cell(model) -> None:
    arm = fb.arm_model(model, payload_mass=(0.0, 1.0))
    q = np.array([[0.2, -0.6, 0.3, -2.0, 0.4, 1.6, 0.5]])
    prev = None
    for half in (0.2, 0.05, 0.01, 0.001):
        w = fb.widths(fb.enclose(arm, q - half, q + half, QD_BAR))
        now = np.array([w[k]["max"] for k in ("M", "g", "payload_g", "J")])
        if prev is not None:
            assert np.all(now < prev)
        prev = now
    assert prev[3] < 0.01          # M keeps the payload mass's own spread [0, 1] kg


def test_point_cell_is_pinocchio(model) -> None:
    arm = fb.arm_model(model)
    q = np.array([[0.0, -0.8, 0.1, -2.3, 0.2, 1.5, 0.8]])
    enc = fb.enclose(arm, q, q, QD_BAR)
    m = pin.crba(model, model.createData(), q[0])
    m = np.triu(m) + np.triu(m, 1).T
    assert np.max(enc.mass[1]) < 1e-12
    assert np.allclose(enc.mass[0][0], m, atol=1e-12)


def test_sin_cos_enclose_the_range() -> None:
    rng = np.random.default_rng(3)
    lo = rng.uniform(-4, 4, 200)
    hi = lo + rng.uniform(0, 1.5, 200)
    s, c = fb.sin_cos(lo, hi, 0)
    x = lo[:, None] + rng.random((200, 50)) * (hi - lo)[:, None]
    assert np.all(np.abs(np.sin(x) - s.c[:, None]) <= s.rad[:, None])
    assert np.all(np.abs(np.cos(x) - c.c[:, None]) <= c.rad[:, None])


ARM_SPEC = "signal x, y, z\nhorizon 2\nregion S = ball([0.3, 0.0, 0.5], 0.08)\nspec G[0,2] S\n"
ARM_CASE = """spec: arm.stl
system: {{model: franka, initial_state: [0.3, 0.0, 0.5]{extra}}}
tube: {{L_c: 0.25, L_r: 0.05, r_min: 0.02, grid_spacing: 0.05}}
controller: {{p_v: 0.3, q_v: 0.1, mu_v: 2.0}}
simulation: {{dt: 0.001}}
"""


def _still_tube():
    import torch

    from pinstt.tube.network import TubeNet

    net = TubeNet(3, 2.0, width=4, depth=1, activation="tanh", r_floor=0.0,
                  c_offset=[0.3, 0.0, 0.5], c_scale=[1.0, 1.0, 1.0], r_scale=1.0).double()
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.head.bias[3] = math.log(math.expm1(0.03))
    return net


@pytest.mark.parametrize("extra", ["", ", payload_mass: 1.0, disturbance_bound: 3.0"])
def test_arm_certificate_tube_certified_tracking_not_proven(tmp_path: Path, extra: str) -> None:
    from pinstt.case.config import load_case
    from pinstt.certify.certificate import tracking_verdict
    from pinstt.certify.verify import verify_tube
    from pinstt.stl import parse_file

    (tmp_path / "arm.stl").write_text(ARM_SPEC)
    (tmp_path / "arm.yaml").write_text(ARM_CASE.format(extra=extra))
    case = load_case(tmp_path / "arm.yaml")
    v = verify_tube(_still_tube(), parse_file(case.spec_path), case)
    assert v.passed                                  # the tube part certifies as before
    assert not v.tracking_proven
    checks = {c.name: c for c in v.checks if c.part == "tracking"}
    assert set(checks) == {"joint_speed", "initial_velocity", "joint_box", "stage1", "feas2",
                           "sampled_data"}
    assert checks["joint_speed"].passed and checks["initial_velocity"].passed
    assert not checks["joint_box"].passed
    assert not checks["stage1"].passed and checks["stage1"].detail["sigma_min_lower_bound"] == 0.0
    assert not checks["feas2"].passed and math.isfinite(checks["feas2"].margin)
    # the coupling alone fails at a posture in the box: the failure is not the enclosures' slack
    assert checks["feas2"].detail["coupling_witness"]["margin"] < 0
    verdict = tracking_verdict(v)
    assert verdict["proven"] is False and "feas2" in verdict["reason"]
    if extra:
        assert max(checks["feas2"].detail["payload_gravity_bound"]) > 5.0
        assert max(checks["feas2"].detail["force_torque_bound"]) > 0.0


def test_arm_certificate_survives_its_re_derivation(tmp_path: Path) -> None:
    """Export and simulate re-derive the certificate and refuse on any difference: the arm's
    tracking part must be deterministic (no timings) and strict JSON (no NaN)."""
    import json

    from pinstt.case.config import load_case
    from pinstt.certify.certificate import build_certificate, differences
    from pinstt.certify.custody import rederive
    from pinstt.certify.verify import verify_tube
    from pinstt.stl import parse_file

    (tmp_path / "arm.stl").write_text(ARM_SPEC)
    (tmp_path / "arm.yaml").write_text(ARM_CASE.format(extra=""))
    case = load_case(tmp_path / "arm.yaml")
    spec = parse_file(case.spec_path)
    net = _still_tube()
    meta = {"kind": "certificate"}
    text = json.dumps(build_certificate(verify_tube(net, spec, case), spec, case, meta, "0" * 64,
                                        net), allow_nan=False)  # strict JSON, or this raises
    again = rederive(net, spec, case, meta, "0" * 64)
    assert differences(again.certificate, json.loads(text)) == []
