"""Closed-loop tests: plants, disturbances, the quadrotor case on an analytic tube, run_scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _tubes import QUAD_CONTROLLER, QUAD_SYSTEM, AnalyticTube, planar_tube, quadrotor_tube

from pinstt.certify.psi import make_psi
from pinstt.control.feasibility import check_input, check_velocity
from pinstt.errors import ConfigError, TrajectoryError
from pinstt.sim.closed_loop import simulate
from pinstt.sim.scenario import make_plant, run_scenario
from pinstt.control.loop import Plant, TubeSample
from pinstt.systems.disturbance import disturbance_from_config
from pinstt.systems.double_integrator import DoubleIntegrator

SYSTEM = QUAD_SYSTEM
CONTROLLER = QUAD_CONTROLLER
#: 0.6 satisfies feas2 with abar_r = 2.5 (needs <= 4 tanh(5) - 0.796 - 2.5 = 0.7036).
BOUND = 0.6


def test_plants_satisfy_the_protocol() -> None:
    assert isinstance(make_plant(SYSTEM, None), Plant)
    ma = make_plant({"model": "multi_agent", "agents": 2, "dim": 2, "velocity_limit": 1.0,
                     "acceleration_limit": [1.0, 2.0], "initial_state": [[0, 0], [1, 1]]}, None)
    assert isinstance(ma, Plant)
    assert ma.signal_dim == 4 and ma.input_limit.tolist() == [1.0, 2.0, 1.0, 2.0]


def test_exact_discretisation() -> None:
    plant = DoubleIntegrator(2, np.ones(2), np.ones(2), np.array([1.0, 2.0]), np.array([0.5, 0]))
    plant.reset(3)
    u = np.tile([0.2, -0.4], (3, 1))
    for k in range(100):
        plant.step(u, 0.01, k * 0.01)
    np.testing.assert_allclose(plant.x, np.tile([1.0 + 0.5 + 0.1, 2.0 - 0.2], (3, 1)))
    np.testing.assert_allclose(plant.v, np.tile([0.7, -0.4], (3, 1)))


def test_disturbances_respect_their_bounds() -> None:
    x = np.random.default_rng(0).normal(size=(64, 3))
    centre = np.zeros(3)
    rnd = disturbance_from_config({"disturbance": "random", "bound": [0.1, 0.2, 0.3],
                                   "position_bound": 0.05, "seed": 3}, 3)
    rnd.reset(64)
    peak = np.zeros(3)
    for t in np.linspace(0, 50, 500):
        d1, d2 = rnd.sample(t, x, centre)
        peak = np.maximum(peak, np.abs(d2).max(axis=0))
        assert np.all(np.linalg.norm(d1, axis=1) <= 0.05 + 1e-12)
    assert np.all(peak <= [0.1, 0.2, 0.3]) and np.all(peak > 0.5 * np.array([0.1, 0.2, 0.3]))
    worst = disturbance_from_config({"disturbance": "worst_case", "bound": 0.3,
                                     "position_bound": 0.1}, 3)
    d1, d2 = worst.sample(0.0, x, centre)
    np.testing.assert_allclose(d2, 0.3 * np.where(x >= 0, 1.0, -1.0))
    np.testing.assert_allclose(np.linalg.norm(d1, axis=1), 0.1)
    assert np.all(np.sum(d1 * x, axis=1) > 0)  # outward
    with pytest.raises(ConfigError, match=r"scenario\.disturbance"):
        disturbance_from_config({"disturbance": "gusty"}, 3)
    with pytest.raises(ConfigError, match=r"scenario\.bound"):
        disturbance_from_config({"disturbance": "random"}, 3)


def test_quadrotor_feasibility_of_the_test_setting() -> None:
    assert check_velocity(2.0, 1.0, 0.5, 0.4, psi=make_psi()).passed
    assert not check_velocity(2.0, 1.0, 0.5, [0.4] * 3).passed
    assert check_input(4.0, p_v=0.4, q_v=0.002, mu_v=2.0, a_r_bar=2.5, w_bar=BOUND,
                       psi=make_psi()).passed


@pytest.mark.parametrize("scenario, rollouts", [
    ({"disturbance": "none"}, 1),
    ({"disturbance": "worst_case", "bound": BOUND}, 1),
    ({"disturbance": "random", "bound": BOUND, "seed": 1}, 16),
])
def test_quadrotor_stays_in_tube_with_bounded_input(scenario, rollouts) -> None:
    tube = quadrotor_tube()
    res = run_scenario(tube, SYSTEM, CONTROLLER, scenario, t_final=20.0, dt=0.01,
                       rollouts=rollouts, lipschitz=(1.0, 0.5))
    assert tube.calls == [2001]  # one batched evaluation of the whole grid
    s = res.summary
    assert s["initial"]["inside_tube"] and s["initial"]["e_v_within_p_v"]
    assert s["tube"]["exits"] == 0 and s["tube"]["min_margin"] > 0
    assert np.all(res.margin > 0)
    assert np.all(np.abs(res.u) <= 4.0)  # every step, every rollout, every axis
    assert s["input"]["violations"] == 0 and s["input"]["max_abs_over_limit"] <= 1.0
    assert res.x.shape == (2001, rollouts, 3) and res.u.shape == (2001, rollouts, 3)
    feas = s["feasibility"]
    assert feas["feas1"]["passed"] and feas["feas2"]["passed"] and feas["feas2_strict"]["passed"]
    # the paper's 2 > 1 + 0.5 + 0.4 reads p_v as a scalar; per-axis funnels in 3-D need
    # ||(0.4, 0.4, 0.4)|| = 0.69, which 2 m/s does not cover: the strict feas1 fails
    assert not feas["feas1_strict"]["passed"]
    assert s["timing"]["single_vs_batched_max_abs_diff"] < 1e-9
    assert s["timing"]["batched_step_us"]["median"] > 0


def test_worst_case_disturbance_acts_and_feas2_matters() -> None:
    tube = quadrotor_tube()
    nominal = run_scenario(tube, SYSTEM, CONTROLLER, None, t_final=20.0)
    pushed = run_scenario(tube, SYSTEM, CONTROLLER, {"disturbance": "worst_case",
                                                     "bound": BOUND, "position_bound": 0.1},
                          t_final=20.0)
    assert pushed.summary["tube"]["min_margin"] < nominal.summary["tube"]["min_margin"] - 0.003
    # a disturbance beyond the input bound violates feas2 and does push the robot out
    beyond = run_scenario(tube, SYSTEM, CONTROLLER, {"disturbance": "worst_case", "bound": 5.0},
                          t_final=20.0)
    assert not beyond.summary["feasibility"]["feas2"]["passed"]
    assert beyond.summary["tube"]["exits"] == 1


def test_robustness_fn_counts_satisfied_rollouts() -> None:
    tube = planar_tube()
    system = {"model": "double_integrator", "dim": 2, "velocity_limit": 0.15,
              "acceleration_limit": 0.5, "initial_state": [0.5, 0.5]}
    ctl = {"p_v": 0.05, "q_v": 0.005, "mu_v": 0.5, "a_r_bar": 0.2}
    seen = []

    def rho(traj: np.ndarray, dt: float) -> float:
        seen.append((traj.shape, dt))
        return 0.5 - float(np.linalg.norm(traj[-1] - [2.3, 0.5 + 0.5 * np.sin(3.0)]))

    res = run_scenario(tube, system, ctl, {"disturbance": "random", "bound": 0.05, "seed": 4},
                       t_final=30.0, dt=0.05, rollouts=4, robustness_fn=rho)
    assert seen == [((601, 2), 0.05)] * 4
    stl = res.summary["stl"]
    assert stl["satisfied_count"] == 4 and stl["unsatisfied"] == 0
    assert len(stl["robustness"]) == 4 and stl["min_robustness"] > 0


def test_multi_agent_formation_stays_in_per_agent_tubes() -> None:
    off = np.array([1.4, 0, 0, 1.4, -1.4, 0, 0, -1.4])
    tube = AnalyticTube(lambda t: np.tile(np.stack([0.3 * t, 0.3 * t], -1), (1, 4)) + off,
                        lambda t: np.full((t.shape[0], 8), 0.3),
                        lambda t: np.stack([0.6 + 0 * t] * 4, -1),
                        lambda t: np.zeros((t.shape[0], 4)), 8, 20.0)
    system = {"model": "multi_agent", "agents": 4, "dim": 2, "velocity_limit": 0.5,
              "acceleration_limit": 1.0, "initial_state": off.reshape(4, 2).tolist()}
    ctl = {"p_v": 0.05, "q_v": 0.01, "mu_v": 1.0}
    res = run_scenario(tube, system, ctl, {"disturbance": "worst_case", "bound": 0.1},
                       dt=0.02, rollouts=2)
    assert res.groups == 4 and res.agent_r.shape == (1001, 4)
    assert res.summary["tube"]["exits"] == 0 and np.all(np.abs(res.u) <= 1.0)


def test_grid_and_shape_errors() -> None:
    plant = make_plant(SYSTEM, None)
    ctl = plant.make_controller(CONTROLLER)
    with pytest.raises(ConfigError, match="t_final"):
        simulate(quadrotor_tube(), plant, ctl, 1.005, 0.01)
    with pytest.raises(TrajectoryError, match="axes"):
        simulate(planar_tube(), plant, ctl, 1.0, 0.01)
    with pytest.raises(ConfigError, match=r"system\.model"):
        make_plant({"model": "unicycle"}, None)
    with pytest.raises(ConfigError, match=r"system\.initial_state"):
        make_plant({k: v for k, v in SYSTEM.items() if k != "initial_state"}, None)
    with pytest.raises(ConfigError, match=r"system\.acceleration_limit"):
        make_plant({**SYSTEM, "acceleration_limit": [4, 4]}, None)
    with pytest.raises(ConfigError, match="rollouts"):
        run_scenario(quadrotor_tube(), SYSTEM, CONTROLLER, None, rollouts=0)


def test_keep_rollouts_limits_records_not_reductions() -> None:
    res = run_scenario(quadrotor_tube(), SYSTEM, CONTROLLER,
                       {"disturbance": "random", "bound": BOUND, "seed": 2}, t_final=2.0,
                       rollouts=6, keep_rollouts=2)
    assert res.x.shape == (201, 6, 3) and res.u.shape == (201, 2, 3)
    assert res.margin.shape == (201, 6) and len(res.summary["tube"]["min_margin_per_rollout"]) == 6


def test_controller_sees_only_tube_and_measurement() -> None:
    plant = make_plant(SYSTEM, None)
    ctl = plant.make_controller(CONTROLLER)
    out = ctl(TubeSample(0.0, np.ones(3), 0.5, np.zeros(3), 0.0), plant.measure())
    np.testing.assert_array_equal(out.u, np.zeros((1, 3)))


@pytest.mark.parametrize("scenario", ["nominal", "random", "worst_case"])
def test_run_scenario_takes_the_case_files_sections(scenario: str) -> None:
    from pinstt.case.config import load_case

    case = load_case(Path(__file__).resolve().parents[1] / "specs" / "quadrotor.yaml")
    res = run_scenario(quadrotor_tube(), case.system, case.controller, case.scenarios[scenario],
                       t_final=4.0, dt=case.simulation["dt"], rollouts=2,
                       lipschitz=(case.tube["L_c"], case.tube["L_r"]))
    assert res.x.shape == (401, 2, 3) and res.summary["input"]["violations"] == 0
    # the shipped case runs the feedforward law, whose conditions the verifier proves (for its
    # own trained tube: this analytic tube starts at 0.8 m/s, outside the narrow funnel)
    assert not res.summary["initial"]["e_v_within_p_v"]
    assert res.summary["feasibility"]["applicable"] is False


def test_scenario_bound_defaults_to_system_disturbance_bound() -> None:
    plant = make_plant({**SYSTEM, "disturbance_bound": 0.25}, {"disturbance": "worst_case"})
    assert plant.disturbance.bound.tolist() == [0.25] * 3
    ma = make_plant({"model": "multi_agent", "velocity_limit": 0.5, "acceleration_limit": 1.0,
                     "initial_state": [[0, 0], [1, 0], [2, 0]]}, None)
    assert (ma.groups, ma.agent_dim, ma.signal_dim) == (3, 2, 6)
