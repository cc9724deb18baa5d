"""plot_run makes the paper's figures from a simulation log alone (2-D, 3-D, multi-agent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _tubes import QUAD_CONTROLLER, QUAD_SYSTEM, AnalyticTube, planar_tube, quadrotor_tube

from pinstt.errors import ArtifactError
from pinstt.sim.closed_loop import write_simulation_log
from pinstt.sim.mcap_log import McapLog
from pinstt.sim.plot import RunLog, plot_run
from pinstt.sim.scenario import run_scenario

PNG = b"\x89PNG\r\n\x1a\n"


def _check_pngs(paths: list[Path], names: list[str]) -> None:
    assert [p.name for p in paths] == names
    for p in paths:
        data = p.read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000


def test_plot_2d_run(tmp_path: Path) -> None:
    system = {"model": "double_integrator", "dim": 2, "velocity_limit": 0.15,
              "acceleration_limit": 0.5, "initial_state": [0.5, 0.5]}
    res = run_scenario(planar_tube(), system, {"p_v": 0.05, "q_v": 0.005, "mu_v": 0.5}, None,
                       dt=0.05, rollouts=2, regions_for_scene={
                           "S": {"shape": "ball", "center": [0.5, 0.5], "radius": 0.15},
                           "O": {"shape": "box", "center": [1.5, 0.2], "half": [0.2, 0.1]}})
    log, _ = write_simulation_log(res, tmp_path / "omnibot.mcap")
    _check_pngs(plot_run(log, tmp_path / "fig"),
                ["omnibot_spacetime.png", "omnibot_topdown.png", "omnibot_signals.png"])


def test_plot_3d_run(tmp_path: Path) -> None:
    res = run_scenario(quadrotor_tube(), QUAD_SYSTEM, QUAD_CONTROLLER, None, t_final=5.0,
                       regions_for_scene={"O": {"shape": "cylinder", "axis": 2,
                                                "center": [2, 2.5], "radius": 0.5},
                                          "T": {"shape": "box", "center": [3, 3, 2],
                                                "half": [0.5, 0.5, 0.5]}})
    log, _ = write_simulation_log(res, tmp_path / "nominal.mcap")
    _check_pngs(plot_run(log, tmp_path),
                ["nominal_spacetime.png", "nominal_topdown.png", "nominal_signals.png"])


def _moving_pair(radius: float) -> tuple[AnalyticTube, dict]:
    """Two agents 2 m apart moving at (0.2, 0.1) m/s in balls of ``radius``, and their system."""
    off = np.array([1.0, 0.0, -1.0, 0.0])
    tube = AnalyticTube(lambda t: np.tile(np.stack([0.2 * t, 0.1 * t], -1), (1, 2)) + off,
                        lambda t: np.tile(np.full((t.shape[0], 2), [0.2, 0.1]), (1, 2)),
                        lambda t: radius + 0 * t, lambda t: 0 * t, 4, 10.0)
    system = {"model": "multi_agent", "agents": 2, "dim": 2, "velocity_limit": 0.5,
              "acceleration_limit": 1.0, "initial_state": [[1, 0], [-1, 0]]}
    return tube, system


def test_plot_multi_agent_run(tmp_path: Path) -> None:
    tube, system = _moving_pair(0.5)
    res = run_scenario(tube, system, {"p_v": 0.05, "q_v": 0.01, "mu_v": 1.0,
                                      "agent_radius": "joint_inner"}, None, dt=0.05)
    log, _ = write_simulation_log(res, tmp_path / "formation.mcap")
    _check_pngs(plot_run(log, tmp_path), ["formation_spacetime.png", "formation_topdown.png",
                                          "formation_signals.png"])


def test_plot_multi_agent_names_from_metadata(tmp_path: Path) -> None:
    """The spec's agent and component names reach the figures through the log's metadata."""
    tube, system = _moving_pair(0.02)
    res = run_scenario(tube, system, {"p_v": 0.05, "q_v": 0.01, "mu_v": 1.0}, None, dt=0.05)
    log, _ = write_simulation_log(res, tmp_path / "pair.mcap", extra_meta={
        "components": ["east", "north"], "agent_names": ["lead", "wing"]})
    run = RunLog(log)
    assert run.names == ("east", "north") and run.agent_names == ("lead", "wing")
    assert run.signal_names() == ["lead.east", "lead.north", "wing.east", "wing.north"]
    assert run.distance().shape == (len(run.t), 1, 2)
    # a tube thin against the map (0.02 m over ~3 m) gets the zoomed inset
    _check_pngs(plot_run(log, tmp_path), ["pair_spacetime.png", "pair_topdown.png",
                                          "pair_signals.png"])


@pytest.mark.arm
def test_plot_arm_run(tmp_path: Path) -> None:
    """The arm's log carries its joint speeds; its signal figure is drawn from them."""
    pytest.importorskip("pinocchio", reason="the arm needs pinocchio")
    from pinstt.sim.closed_loop import simulate
    from pinstt.systems.franka import SEQUENTIAL_REACH_TARGETS, TAU_BAR, scenario_plant

    start = np.asarray(SEQUENTIAL_REACH_TARGETS["S"][0], dtype=float)
    tube = AnalyticTube(lambda t: start + np.stack([0 * t, 0.02 * t, 0 * t], -1),
                        lambda t: np.stack([0 * t, 0.02 + 0 * t, 0 * t], -1),
                        lambda t: 0.03 + 0 * t, lambda t: 0 * t, 3, 0.2)
    arm = scenario_plant("nominal", initial_state=start.tolist())
    res = simulate(tube, arm, arm.make_controller({}), 0.2, 0.001)
    assert res.extra["dq"].shape == (201, 1, 7)
    log, _ = write_simulation_log(res, tmp_path / "arm.mcap",
                                  extra_meta={"components": ["x", "y", "z"]})
    run = RunLog(log)
    assert run.arm and run.input_unit == "N·m" and run.funnel_unit == "rad/s"
    np.testing.assert_allclose(run.dq, res.extra["dq"])
    np.testing.assert_allclose(run.input_limit, TAU_BAR)
    _check_pngs(plot_run(log, tmp_path), ["arm_spacetime.png", "arm_topdown.png",
                                          "arm_signals.png"])


def test_plot_refuses_a_non_simulation_log(tmp_path: Path) -> None:
    with McapLog(tmp_path / "train.mcap", metadata={"stage": "train"}) as log:
        log.write("/loss", 0.0, {"loss": 1.0})
    with pytest.raises(ArtifactError, match="not a pinstt simulation log"):
        plot_run(tmp_path / "train.mcap", tmp_path)
    with pytest.raises(ArtifactError, match="no such log"):
        plot_run(tmp_path / "missing.mcap", tmp_path)
