"""The tracking proof against an adversarial closed loop (tests/_adversarial.py): every controller
setting the schema accepts is proven and held, and so is every shipped point-mass case."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

import _adversarial as adv
from pinstt.certify.bounds import evaluate, net_params
from pinstt.certify.float32 import float32_error_bound
from pinstt.certify.psi import make_psi
from pinstt.certify.tracking import AGENT_RADII, LAWS, TrackingSetup, tracking_checks
from pinstt.control.loop import TubeSample
from pinstt.tube.network import TubeNet

ROOT = Path(__file__).resolve().parents[1]


def _two_agents(seed: int = 0):  # noqa: ANN202 - NetParams
    """A slowly moving 4-D tube: two planar agents sharing a radius of about 1.7."""
    torch.manual_seed(seed)
    net = TubeNet(4, 4.0, width=8, depth=2, activation="tanh", r_floor=1.0, r_scale=1.0,
                  c_offset=[0, 0, 1, 1], c_scale=[1, 1, 1, 1])
    with torch.no_grad():
        net.head.weight.mul_(0.05)
    return net_params(net)


def _setup(p, law: str, agent_radius: str, psi_kind: str, mu_v: float) -> TrackingSetup:  # noqa: ANN001
    psi = make_psi({"kind": psi_kind, "gain": 2.0})
    b = float32_error_bound(p, 256)
    n = 4
    return TrackingSetup(law=law, psi=psi, consts=psi.constants(), vbar=1.0, kappa=1.5,
                         velocity_limit=np.full(n, 3.0), taubar=np.full(n, 10.0),
                         p_v=np.full(n, 0.3 + 0.1 * (mu_v > 0)), q_v=np.full(n, 0.3),
                         mu_v=np.full(n, mu_v), w_bar=np.full(n, 0.2), mass_ratio=(0.9, 1.1),
                         dt=0.005, tolerance=float(b.cover.max()), agents=2, block=2,
                         rate_tolerance=float(b.rates.max()), agent_radius=agent_radius)


def _prove(p, setup: TrackingSetup, offset: float = 0.1):  # noqa: ANN001, ANN202
    c, r, dc, dr = evaluate(p, np.array([0.0]))
    x0 = c[0] + offset
    return tracking_checks(p, setup, 4.0, x0, dc[0], c[0], float(r[0]), dc[0], float(dr[0]),
                           1.0, 1.0), x0


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("agent_radius", AGENT_RADII)
@pytest.mark.parametrize("psi_kind, mu_v", [("tanh_cubic", 0.0), ("tanh", 0.5),
                                            ("saturated_linear", 0.0)])
def test_every_controller_setting_is_proven_and_holds_adversarially(law, agent_radius, psi_kind,
                                                                    mu_v) -> None:
    p = _two_agents()
    setup = _setup(p, law, agent_radius, psi_kind, mu_v)
    (checks, summary), _ = _prove(p, setup)
    assert all(c.passed for c in checks), [(c.name, c.margin) for c in checks if not c.passed]
    out = adv.run(p, setup, summary["start_set"], summary["a_r_bar_proven"], 4.0,
                  per_strategy=1, budget=3000)
    assert (out.tube_exits, out.funnel_exits, out.input_violations) == (0, 0, 0), out
    assert out.max_dv_r_dt <= out.proven_a_r  # a difference quotient never exceeds the sup
    assert out.max_funnel_ratio > 0.9  # the starts really sit on the start set's edge


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("agent_radius", AGENT_RADII)
def test_the_proof_reads_the_controllers_own_reference_at_the_start(law, agent_radius) -> None:
    """The joint_inner counterexample: the proof computed e_v(0) with the shared r while the
    controller steered into r / sqrt(K). Now both use the agent radius."""
    p = _two_agents()
    setup = _setup(p, law, agent_radius, "tanh_cubic", 0.0)
    (checks, _), x0 = _prove(p, setup, offset=0.3)
    c, r, dc, dr = evaluate(p, np.array([0.0]))
    ctl = adv.controller_for(setup)
    v_r0 = ctl.reference(TubeSample(0.0, c[0], float(r[0]), dc[0], float(dr[0])), x0[None, :])[0]
    initial = next(ch for ch in checks if ch.name == "initial_velocity")
    np.testing.assert_allclose(initial.detail["v_r0"], v_r0, rtol=1e-12, atol=1e-15)
    if agent_radius == "joint_inner":  # a start outside r / sqrt(K) is no start of the set
        far = _prove(p, setup, offset=0.9 * float(r[0]) / np.sqrt(2))[0][0]
        stage1 = next(ch for ch in far if ch.name == "stage1_invariance")
        assert not stage1.passed


def test_joint_inner_uses_the_agent_radius_in_every_bound() -> None:
    p = _two_agents()
    shared = _prove(p, _setup(p, "paper", "shared", "tanh_cubic", 0.0))[0]
    inner = _prove(p, _setup(p, "paper", "joint_inner", "tanh_cubic", 0.0))[0]
    a_s, a_i = np.max(shared[1]["a_r_bar_proven"]), np.max(inner[1]["a_r_bar_proven"])
    assert a_i > 1.3 * a_s  # abar_r ~ 1 / rho: sqrt(2) larger on r / sqrt(2)
    assert inner[1]["start_set"]["rho0"] == pytest.approx(shared[1]["start_set"]["rho0"]
                                                          / np.sqrt(2))


POINT_MASS_CASES = ("quadrotor", "omnibot", "narrow-passage", "stlcg-1", "stlcg-2",
                    "stlfrag-1", "stlfrag-2", "formation")


@pytest.fixture(scope="module")
def shipped_tubes():  # noqa: ANN201 - {case: NetParams}
    """Every shipped point-mass case's tube: artifacts/<case>/tube.npz where it is built and
    certifies, else trained here (training is deterministic: the same tube)."""
    from pinstt.baselines.ours import synthesise
    from pinstt.tube.store import load_tube

    tubes = {}
    for case in POINT_MASS_CASES:
        stored = ROOT / "artifacts" / case / "tube.npz"
        tubes[case] = (load_tube(stored)[0] if stored.exists()
                       else synthesise(case, ROOT / "specs", ROOT / "artifacts")["params"])
    return tubes


@pytest.mark.slow
@pytest.mark.parametrize("case", POINT_MASS_CASES)
def test_shipped_case_holds_against_the_adversary(case, shipped_tubes) -> None:
    net = shipped_tubes[case]
    setup, start, a_r, proven = adv.setup_and_start(ROOT / "specs" / f"{case}.yaml", net)
    assert proven, f"{case}: tracking not proven"
    out = adv.run(net, setup, start, a_r, float(net_params(net).t_final), per_strategy=1,
                  budget=15_000)
    assert (out.tube_exits, out.funnel_exits, out.input_violations) == (0, 0, 0), out
    assert out.max_dv_r_dt <= out.proven_a_r, out
