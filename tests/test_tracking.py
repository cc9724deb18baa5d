"""The tracking proof: second-derivative bounds, Psi constants, the proven |dv_r/dt| against
closed-loop finite differences, the zero-order-hold check, and the simulate verdict."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pinstt.certify.bounds import evaluate, net_params
from pinstt.certify.curvature import curvature_bounds, evaluate_second
from pinstt.certify.psi import make_psi
from pinstt.certify.tracking import (TrackingSetup, cell_bounds, reference_rate_bound,
                                     tracking_checks)
from pinstt.control.controller import Funnel, TwoStageController
from pinstt.sim.guarantee import coverage, judge
from pinstt.control.loop import Measurement, TubeSample
from pinstt.tube.network import TubeNet


def _net(activation: str = "tanh", seed: int = 0, dim: int = 2, t_final: float = 10.0,
         r_floor: float = 0.3) -> TubeNet:
    torch.manual_seed(seed)
    net = TubeNet(dim, t_final, width=16, depth=2, activation=activation, r_floor=r_floor)
    with torch.no_grad():
        net.head.weight.mul_(0.3)
    return net


@pytest.mark.parametrize("activation", ["tanh", "silu"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_curvature_bounds_contain_dense_values(activation: str, seed: int) -> None:
    net = _net(activation, seed)
    t = np.linspace(0.0, 10.0, 40001)
    d2c, d2r = evaluate_second(net, t)
    c, r, dc, dr = evaluate(net, t)
    # the second derivative agrees with a finite difference of the exact first derivative
    h = t[1] - t[0]
    np.testing.assert_allclose((dc[2:] - dc[:-2]) / (2 * h), d2c[1:-1], atol=1e-6)
    np.testing.assert_allclose((dr[2:] - dr[:-2]) / (2 * h), d2r[1:-1], atol=1e-6)
    edges = np.linspace(0.0, 10.0, 201)
    b = curvature_bounds(net, edges[:-1], edges[1:])
    k = np.minimum((t / 10.0 * 200).astype(int), 199)
    assert np.all(d2c >= b.d2c_lo[k]) and np.all(d2c <= b.d2c_hi[k])
    assert np.all(d2r >= b.d2r_lo[k]) and np.all(d2r <= b.d2r_hi[k])
    assert np.all(dc >= b.dc_lo[k]) and np.all(dc <= b.dc_hi[k])
    assert np.all(r >= b.r_lo[k]) and np.all(r <= b.r_hi[k])
    # and they are not vacuous: within a factor 2 of the true extremes
    assert b.abs_d2c.max() < 2 * np.abs(d2c).max() + 1e-9


@pytest.mark.parametrize("kind,gain", [("tanh_cubic", 5.0), ("tanh_cubic", 1.0), ("tanh", 3.0),
                                       ("saturated_linear", 2.0)])
def test_psi_constants_bound_the_dense_values(kind: str, gain: float) -> None:
    psi = make_psi({"kind": kind, "gain": gain})
    consts = psi.constants()
    e = np.linspace(1e-6, 1.0, 400001)
    v = psi(e)
    assert consts.slope_sup >= np.max(np.gradient(v, e)) - 1e-6
    assert consts.ratio_sup >= np.max(v / e)
    y = np.linspace(0.0, 0.95 * psi.at_one, 50)
    inv = consts.inverse(y)
    assert np.all(psi(inv) >= y - 1e-12)  # rounded up: Psi(inverse(y)) >= y


def test_psi_without_proven_constants_is_refused() -> None:
    from pinstt.certify.psi import Psi, psi_constants
    from pinstt.errors import ConfigError

    odd = Psi("mine", 1.0, np.tanh, np.tanh)
    with pytest.raises(ConfigError, match="no proven constants"):
        psi_constants(odd)


def _setup(law: str, *, p_v: float = 0.25, dt: float = 0.01, w_bar: float = 0.2,
           mass: tuple[float, float] = (0.9, 1.2), taubar: float = 6.0) -> TrackingSetup:
    psi = make_psi({"kind": "tanh_cubic", "gain": 5.0})
    n = 2
    return TrackingSetup(law=law, psi=psi, consts=psi.constants(), vbar=2.0, kappa=1.5,
                         velocity_limit=np.full(n, 5.0), taubar=np.full(n, taubar),
                         p_v=np.full(n, p_v), q_v=np.full(n, p_v), mu_v=np.zeros(n),
                         w_bar=np.full(n, w_bar), mass_ratio=mass, dt=dt, tolerance=1e-6,
                         agents=1, block=n)


def _at_start(net: TubeNet, dv: float = 0.0) -> tuple:
    """tracking_checks' start arguments: the robot at c(0) moving at c'(0) + dv, L_c = L_r = 1."""
    c, r, dc, dr = evaluate(net, np.array([0.0]))
    return (c[0], dc[0] + dv, c[0], float(r[0]), dc[0], float(dr[0]), 1.0, 1.0)


def _closed_loop_rates(net: TubeNet, setup: TrackingSetup, rollouts: int = 200,
                       seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Finite-difference |dv_r/dt| per step (T-1, R, n), and z and e_v/gamma along the way."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, net.t_final + 1e-9, setup.dt)
    c, r, dc, dr = evaluate(net, t)
    funnel = Funnel(setup.p_v, setup.q_v, setup.mu_v)
    ctl = TwoStageController(setup.psi, setup.vbar, setup.taubar, funnel, law=setup.law,
                             kappa=setup.kappa)
    # random starts inside the tube and funnel
    direction = rng.normal(size=(rollouts, 2))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    x = c[0] + direction * r[0] * rng.uniform(0, 0.6, size=(rollouts, 1))
    out0 = ctl(TubeSample(0.0, c[0], float(r[0]), dc[0], float(dr[0])),
               Measurement(x, np.zeros_like(x)))
    v = out0.v_ref + rng.uniform(-0.5, 0.5, size=x.shape) * setup.p_v
    mass = rng.uniform(*setup.mass_ratio, size=(rollouts, 1))
    w = rng.uniform(-1, 1, size=(rollouts, 2)) * setup.w_bar
    vrs, zs, eps = [], [], []
    for k in range(t.size):
        out = ctl(TubeSample(float(t[k]), c[k], float(r[k]), dc[k], float(dr[k])),
                  Measurement(x, v))
        vrs.append(out.v_ref)
        zs.append(np.linalg.norm(x - c[k], axis=1) / r[k])
        eps.append(np.max(np.abs(out.e_v) / out.gamma, axis=1))
        if k % 50 == 0:  # piecewise-constant disturbance, redrawn now and then
            w = rng.uniform(-1, 1, size=(rollouts, 2)) * setup.w_bar
        acc = out.u / mass + w
        x = x + v * setup.dt + 0.5 * setup.dt ** 2 * acc
        v = v + acc * setup.dt
    vr = np.stack(vrs)
    return np.abs(np.diff(vr, axis=0)) / setup.dt, np.stack(zs), np.stack(eps), t


@pytest.mark.parametrize("seed", [0, 1])
def test_proven_reference_rate_dominates_closed_loop_finite_differences(seed: int) -> None:
    net = _net(seed=seed)
    setup = _setup("feedforward")
    p = net_params(net)
    checks, summary = tracking_checks(p, setup, net.t_final, *_at_start(net))
    assert all(ch.passed for ch in checks), [(ch.name, ch.margin) for ch in checks]
    b = cell_bounds(p, setup, net.t_final)
    bound = reference_rate_bound(b, setup, summary["zeta"])["a_r"]  # (cells, n)
    rates, z, eps, t = _closed_loop_rates(net, setup)
    # each control step is one cell here (cells are multiples of dt)
    assert b.t_lo.size == rates.shape[0]
    assert np.all(rates <= bound[:, None, :] + 1e-9)
    # and the invariants the bound assumed held along the way
    assert np.all(z < summary["zeta"] + 1e-9) and np.all(eps < 1.0)
    assert np.max(rates) > 0.05 * np.max(bound)  # the check is not vacuous


def test_paper_law_bound_dominates_its_closed_loop() -> None:
    net = _net(seed=4, r_floor=0.5)
    setup = _setup("paper", p_v=0.2, taubar=200.0, dt=0.001)
    b = cell_bounds(net_params(net), setup, net.t_final)
    bound = reference_rate_bound(b, setup, 1.0)["a_r"]
    rates, z, eps, t = _closed_loop_rates(net, setup, rollouts=50)
    assert np.all(z < 1.0) and np.all(eps < 1.0)
    assert np.all(rates <= bound[:, None, :] + 1e-9)


def test_wide_funnel_or_coarse_step_is_not_proven() -> None:
    net = _net(seed=0)
    p = net_params(net)
    args = _at_start(net)
    wide = {ch.name: ch for ch in tracking_checks(p, _setup("feedforward", p_v=3.0, taubar=1.0),
                                                  net.t_final, *args)[0]}
    assert not wide["feas2"].passed and wide["feas2"].margin < 0
    coarse = {ch.name: ch for ch in tracking_checks(p, _setup("feedforward", dt=0.05),
                                                    net.t_final, *args)[0]}
    assert not coarse["sampled_data"].passed
    assert coarse["sampled_data"].detail["one_step_margin"] < 0


def test_initial_velocity_outside_the_funnel_is_not_proven() -> None:
    net = _net(seed=0)
    checks, _ = tracking_checks(net_params(net), _setup("feedforward"), net.t_final,
                                *_at_start(net, dv=0.4))
    first = {ch.name: ch for ch in checks}["initial_velocity"]
    assert not first.passed and first.margin < 0


def test_coverage_and_verdict() -> None:
    system = {"disturbance_bound": 0.5, "mass_ratio": [1.0, 1.2]}
    assert coverage(system, {"disturbance": "random", "bound": 0.3}, 0.01, 0.01, 3) == []
    assert coverage(system, {"disturbance": "none", "mass_ratio": 1.2}, 0.01, 0.01, 3) == []
    assert "mass ratio" in coverage(system, {"mass_ratio": 1.5}, 0.01, 0.01, 3)[0]
    assert "disturbance bound" in coverage(system, {"disturbance": "worst_case", "bound": 0.8},
                                           0.01, 0.01, 3)[0]
    assert "control step" in coverage(system, {}, 0.02, 0.01, 3)[0]
    ok = {"tube": {"exits": 0, "min_margin": 0.1}, "input": {"violations": 0},
          "funnel": {"rollouts_outside": 0, "max_abs_e_v_over_gamma": 0.5}}
    bad = {**ok, "tube": {"exits": 2, "min_margin": -0.01}}
    assert not judge(ok, True, [])["violated"]
    assert judge(bad, True, [])["violated"]
    assert not judge(bad, True, ["stress"])["violated"]  # stress tests are reported, not failed
    assert not judge(bad, False, [])["violated"]  # nothing was proven


def test_drift_budget_is_the_largest_drift_the_hold_conditions_accept() -> None:
    from pinstt.certify.design import drift_budget

    setup = _setup("feedforward", p_v=0.2, taubar=6.0)
    gamma = np.array([[0.05, 0.2], [0.2, 0.3]])
    d = drift_budget(gamma, setup)
    m_lo, m_hi = setup.mass_ratio

    def holds(drift: np.ndarray) -> np.ndarray:
        eps = setup.consts.inverse(np.clip(drift * m_hi / setup.taubar, 0, 1))
        return ((drift < setup.psi.at_one * setup.taubar / m_hi)
                & ((1 - eps) * gamma >= drift * setup.dt)
                & ((setup.taubar / m_lo + drift) * setup.dt <= gamma))

    ok = d > 0
    assert np.all(holds(np.where(ok, d, 0.0))[ok])
    assert not np.any(holds(np.where(ok, d * 1.01 + 1e-9, 0.0))[ok])  # and it is the largest
    assert d[0, 0] < 0  # a 0.05 m/s funnel cannot hold a 6 m/s^2 input at dt = 0.01 (0.067/step)


def test_design_refuses_limits_no_tube_can_meet(case_copy, capsys) -> None:
    from pinstt.commands.cli import main

    ok = case_copy("stlcg-1")
    assert main(["design", "--case", str(ok)]) == 0
    assert "tracking can be proven" in capsys.readouterr().out
    text = ok.read_text().replace("disturbance_bound: 0.1", "disturbance_bound: 0.9")
    bad = case_copy("stlcg-1", yaml_text=text)
    assert main(["design", "--case", str(bad)]) == 4
    out = capsys.readouterr()
    assert "cannot absorb the disturbance" in out.err and "Traceback" not in out.err


def test_the_proof_is_coarse_first_and_fine_only_when_a_check_fails() -> None:
    """Cells of several control steps bound every step in them, so a coarse pass that proves
    everything is a proof; a failure there is decided on the finest cells instead."""
    from pinstt.certify.tracking import COARSE_CELLS, MAX_CELLS, _cell_count

    net = _net(seed=0, t_final=100.0)
    p = net_params(net)
    args = _at_start(net)
    steps = int(round(100.0 / 0.01))
    assert COARSE_CELLS < steps <= MAX_CELLS  # the two passes differ on this horizon
    checks, summary = tracking_checks(p, _setup("feedforward"), net.t_final, *args)
    assert all(ch.passed for ch in checks), [(ch.name, ch.margin) for ch in checks]
    assert summary["cells"] == _cell_count(100.0, 0.01, COARSE_CELLS) < steps
    failing, summary = tracking_checks(p, _setup("feedforward", p_v=3.0, taubar=1.0),
                                       net.t_final, *args)
    assert not all(ch.passed for ch in failing)
    assert summary["cells"] == steps  # redone on one cell per control step


@pytest.mark.parametrize("law,mu_v", [("feedforward", 0.0), ("feedforward", 0.3),
                                      ("paper", 0.0)])
def test_coarse_cells_never_prove_more_than_fine_ones(law: str, mu_v: float) -> None:
    """The premise of the coarse pass: a cell of two control steps contains both, so every
    margin it proves is at most the margin of the one-step cells."""
    from dataclasses import replace

    from pinstt.certify.tracking import _checks_on_cells

    net = _net(seed=1, t_final=100.0)
    p = net_params(net)
    args = (p, replace(_setup(law), mu_v=np.full(2, mu_v), p_v=np.full(2, 0.4)), net.t_final,
            *_at_start(net))
    coarse, cs = _checks_on_cells(*args, max_cells=5_000)
    fine, fs = _checks_on_cells(*args, max_cells=10_000)
    assert (cs["cells"], fs["cells"]) == (5_000, 10_000)
    for a, b in zip(coarse, fine):
        assert a.name == b.name and a.margin <= b.margin + 1e-12 * max(1.0, abs(b.margin)), a.name
