"""Warm start (pinstt/tube/warm_start.py): the Hermite path, waypoint checks, the fit, and the
declared paths of the shipped hard cases (each must already satisfy its task as a tube)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from pinstt.case.config import load_case
from pinstt.certify.collocation import make_collocation
from pinstt.commands.cli import main
from pinstt.errors import ConfigError
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.stl.tube_bounds import tube_robustness
from pinstt.systems.settings import system_settings
from pinstt.tube.train import TubeObjective, build_network, initial_state
from pinstt.tube.warm_start import (FIT_PER_MOVE, FIT_PER_SECOND, Waypoint, hermite_path,
                                    parse_waypoints, waypoint_grid, warm_start)

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"

SPEC_2D = """signal x, y
horizon 20
region A = ball([0, 0], 0.5)
region B = ball([3, 1], 0.5)
spec F[0,20] B
"""


def case_2d(tmp_path: Path, warm: str) -> tuple:
    """A small 2-D case with the given ``warm_start:`` block (YAML, indented two spaces)."""
    (tmp_path / "task.stl").write_text(SPEC_2D)
    (tmp_path / "task.yaml").write_text(
        "system: {model: double_integrator, velocity_limit: 2, acceleration_limit: 4,"
        " initial_state: [0, 0]}\n"
        "tube: {L_c: 1.0, L_r: 0.2, r_min: 0.05, grid_spacing: 0.1, width: 16, depth: 2}\n"
        f"training:\n  warm_start:\n{warm}")
    return load_case_and_spec(tmp_path / "task.yaml")


def test_hermite_path_passes_the_waypoints_and_rests_where_told() -> None:
    wps = [Waypoint(0.0, np.array([0.0, 0.0])), Waypoint(4.0, np.array([2.0, 0.0])),
           Waypoint(8.0, np.array([2.0, 2.0]), hold=2.0, stop=True),
           Waypoint(12.0, np.array([0.0, 2.0]))]
    t = np.linspace(0.0, 14.0, 14001)
    pos, vel = hermite_path(wps, t)
    for w in wps:
        assert np.allclose(pos[np.searchsorted(t, w.t)], w.point, atol=1e-9)
    hold = (t >= 8.0) & (t <= 10.0)
    assert np.allclose(pos[hold], [2.0, 2.0]) and np.allclose(vel[hold], 0.0)
    assert np.allclose(vel[0], 0.0) and np.allclose(vel[-1], 0.0) and np.allclose(pos[-1], [0, 2])
    # C1: the velocity is the derivative of the position and has no jumps
    fd = np.gradient(pos, t, axis=0)
    assert np.max(np.abs(fd - vel)[5:-5]) < 1e-3
    assert np.max(np.abs(np.diff(vel, axis=0))) < 1e-2  # accel * dt, no jump of ~0.25
    # a pass-through waypoint keeps moving (Catmull-Rom tangent (p2 - p0) / (t2 - t0))
    assert np.allclose(vel[np.searchsorted(t, 4.0)], [0.25, 0.25], atol=1e-6)


def test_waypoint_grid_resolves_every_move() -> None:
    """The fit's grid has FIT_PER_SECOND samples a second, and FIT_PER_MOVE on the shortest move
    (a hold does not count as a move), whatever the horizon."""
    pts = [Waypoint(0.0, np.zeros(2)), Waypoint(10.0, np.ones(2), hold=5.0),
           Waypoint(15.5, np.zeros(2)), Waypoint(40.0, np.ones(2))]
    t = waypoint_grid(pts, 40.0, 10_000)
    step = float(np.diff(t).max())
    assert t[0] == 0.0 and t[-1] == 40.0 and np.allclose(np.diff(t), step)
    assert step <= 0.5 / FIT_PER_MOVE + 1e-12          # the 0.5 s move from 15 to 15.5 s
    slow = waypoint_grid([Waypoint(0.0, np.zeros(2)), Waypoint(100.0, np.ones(2))], 100.0, 10_000)
    assert float(np.diff(slow).max()) <= 1.0 / FIT_PER_SECOND + 1e-12
    blink = [Waypoint(0.0, np.zeros(2)), Waypoint(1e-3, np.ones(2)), Waypoint(60.0, np.zeros(2))]
    assert len(waypoint_grid(blink, 60.0, 241)) == 241     # capped, not 480 001 points


@pytest.mark.parametrize("entry, words", [
    ("    waypoints: [{t: 0, at: Nowhere}]\n", "unknown region 'Nowhere'"),
    ("    waypoints: [{t: 5, at: A}, {t: 2, at: B}]\n", "must follow the previous"),
    ("    waypoints: [{t: 0, at: A}, {t: 19, at: B, hold: 2}]\n", "within the horizon"),
    ("    waypoints: [{t: 0, at: [1, 2, 3]}]\n", "expected 2 numbers"),
    ("    waypoints: [{t: 0, at: A, formation: {centre: [0, 0]}}]\n", "exactly one of"),
    ("    waypoints: [{t: 0, formation: {centre: [0, 0]}}]\n", "multi-agent"),
])
def test_bad_waypoints_name_the_key(tmp_path: Path, entry: str, words: str,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ConfigError, match="training.warm_start.waypoints") as err:
        case_2d(tmp_path, entry)  # loading the case checks them, as every stage does
    assert words in str(err.value)
    for stage in ("sample", "plan"):  # refused up front, not only by train
        out = tmp_path / stage
        assert main([stage, "--case", str(tmp_path / "task.yaml"), "-o",
                     str(out / "x.npz")]) == 2
        err_text = capsys.readouterr().err
        assert words in err_text and "Traceback" not in err_text and not out.exists()


def test_schema_keeps_warm_start_strict(tmp_path: Path) -> None:
    (tmp_path / "task.stl").write_text(SPEC_2D)
    path = tmp_path / "task.yaml"
    path.write_text("system: {model: double_integrator, initial_state: [0, 0]}\n"
                    "tube: {L_c: 1, L_r: 0.2}\n"
                    "training: {warm_start: {waypoints: [{t: 0, at: A, speed: 1}]}}\n")
    with pytest.raises(ConfigError, match="speed"):
        load_case(path)
    path.write_text("system: {model: double_integrator, initial_state: [0, 0]}\n"
                    "tube: {L_c: 1, L_r: 0.2}\ntraining: {warm_start: {epochs: 10}}\n")
    with pytest.raises(ConfigError, match="waypoints"):
        load_case(path)


def test_formation_waypoint_scales_x0_about_its_centroid() -> None:
    case, spec = load_case_and_spec(SPECS / "formation.yaml")
    x0 = initial_state(spec, case)
    case.training["warm_start"] = {"waypoints": [
        {"t": 0, "formation": {"centre": [0, 0], "scale": 1}},
        {"t": 10, "formation": {"centre": [3, 4], "scale": 0.5}},
        {"t": 20, "at": ["Goal1", "Goal2", "Goal3", "Goal4"]}]}
    wps = parse_waypoints(spec, case, x0)
    assert np.allclose(wps[0].point, x0)
    assert np.allclose(wps[1].point.reshape(4, 2), [3, 4] + 0.5 * x0.reshape(4, 2))
    assert np.allclose(wps[2].point.reshape(4, 2).mean(0), [13, 13])


def test_fit_follows_the_path_and_pins_the_start(tmp_path: Path) -> None:
    case, spec = case_2d(tmp_path, "    epochs: 1500\n    learning_rate: 0.01\n"
                                   "    timescale: 1\n    radius: 0.1\n"
                                   "    waypoints: [{t: 0, at: A}, {t: 8, at: B, hold: 4}, "
                                   "{t: 20, at: [0, 1]}]\n")
    coll = make_collocation(spec, case.tube, str(case.path))
    torch.manual_seed(0)
    net = build_network(spec, case)
    report = warm_start(net, spec, case, coll)
    assert report.epochs == 1500 and report.max_centre_error < 0.05
    assert report.max_radius_error < 0.02 and report.peak_speed < case.tube["L_c"]
    with torch.no_grad():
        c, r, _, _ = net(torch.tensor([0.0, 10.0]))
    assert float(torch.linalg.norm(c[0])) < 0.01
    assert np.allclose(c[1].numpy(), [3, 1], atol=0.05)
    # the fitted tube already meets the task (in B by t = 10 s)
    objective = TubeObjective(spec, case, coll, torch.float32)
    with torch.no_grad():
        terms, rho = objective.terms(net, 0.0)
    assert float(rho) > case.tube["delta"] and float(terms["robustness"]) == 0.0


@pytest.mark.parametrize("name", ["omnibot", "formation", "franka"])
def test_declared_path_of_each_hard_case_meets_its_task(name: str) -> None:
    """The waypoint schedule itself, as a tube of the warm-start radius inflated like the
    verifier's cells, has a positive robustness lower bound and respects L_c: a guard against
    edits of the spec or the waypoints that break the schedule's timing."""
    case, spec = load_case_and_spec(SPECS / f"{name}.yaml")
    coll = make_collocation(spec, case.tube, str(case.path))
    wps = parse_waypoints(spec, case, initial_state(spec, case))
    c, _ = hermite_path(wps, coll.t)
    _, v = hermite_path(wps, np.linspace(0.0, spec.horizon, 20001))
    assert np.max(np.linalg.norm(v, axis=-1)) <= case.tube["L_c"] * 1.001
    radius = case.training["warm_start"]["radius"]
    inflate = (case.tube["L_c"] + case.tube["L_r"]) * coll.spacing / 2
    rad = np.full((len(coll.t), spec.layout.n_agents),
                  radius + inflate + case.tube["float_tolerance"])
    assert float(tube_robustness(spec, c, rad, coll.spacing).lo) > 0.0


def test_simulate_passes_the_arm_and_multi_agent_system_keys() -> None:
    case, spec = load_case_and_spec(SPECS / "franka.yaml")
    case.system.update(substeps=2, integrator="rk4", armature=0.2)
    arm = system_settings(case, spec)
    assert {"substeps": 2, "integrator": "rk4", "armature": 0.2}.items() <= arm.items()
    case, spec = load_case_and_spec(SPECS / "formation.yaml")
    agents = system_settings(case, spec)
    assert agents["agents"] == 4 and agents["dim"] == 2


PLAN_SPEC = """signal x, y
horizon 30
region A = corners([2, -0.5], [3, 0.5])
region B = corners([2, 2], [3, 3])
region O = corners([0.8, -0.3], [1.4, 1.6])
spec (F[0,12] A) & (F[15,30] B) & (G[0,30] !O)
"""


def plan_case(tmp_path: Path, extra: str = "") -> tuple:
    """A 2-D reach-avoid task with a plan from ``pinstt plan`` (case, spec, plan path)."""
    from pinstt.commands.cli import main

    (tmp_path / "task.stl").write_text(PLAN_SPEC)
    (tmp_path / "task.yaml").write_text(
        "system: {model: double_integrator, velocity_limit: 1, acceleration_limit: 0.5,"
        " initial_state: [0, 0]}\n" + extra)
    plan = tmp_path / "plan.npz"
    assert main(["plan", "--case", str(tmp_path / "task.yaml"), "-o", str(plan), "--quiet"]) == 0
    case, spec = load_case_and_spec(tmp_path / "task.yaml")
    return case, spec, plan


def test_quick_fit_follows_the_plan_closely_at_once(tmp_path: Path) -> None:
    """The least-squares head alone (no Adam step) already follows the plan within a few
    centimetres and pins c(0) to x0; the slow fit's first steps do not."""
    from pinstt.tube.warm_start import corner_time, fit_head, plan_path, plan_radius

    case, spec, plan = plan_case(tmp_path)
    t_np = np.linspace(0.0, spec.horizon, 4 * int(spec.horizon) + 1)
    goal, vel, margin = plan_path(plan, t_np)
    assert 0 < corner_time(t_np, vel) < spec.horizon
    torch.manual_seed(0)
    net = build_network(spec, case).double()
    from pinstt.tube.warm_start import spread_first_layer

    spread_first_layer(net, max(corner_time(t_np, vel), spec.horizon / net.width), 0)
    t = torch.as_tensor(t_np)
    radius = plan_radius(margin, case.tube)
    fit_head(net, t, torch.as_tensor(goal), torch.as_tensor(vel), torch.zeros(2), radius,
             0.1 * (spec.horizon / 10) ** 2)
    with torch.no_grad():
        c, r, _, _ = net(t)
    error = (c.numpy() - goal)
    assert np.max(np.linalg.norm(error, axis=1)) < 0.15
    assert np.mean(np.linalg.norm(error, axis=1)) < 0.05
    assert float(torch.linalg.norm(c[0])) < 0.05
    assert np.allclose(r.numpy(), radius, rtol=1e-6)


def test_quick_attempt_certifies_and_falls_back_when_it_fails(tmp_path: Path,
                                                              monkeypatch) -> None:
    """Train tries the quick fit first; a quick attempt that finds no tube is followed by the
    full fit, and the report counts both attempts' epochs."""
    import io

    import pinstt.tube.train as train_module
    from pinstt.certify.verify import verify_tube

    case, spec, plan = plan_case(tmp_path)
    coll = make_collocation(spec, case.tube, str(case.path))
    net, report = train_module.train(spec, case, coll, progress=False, plan=plan)
    assert verify_tube(net, spec, case).passed
    # a quick attempt allowed a single epoch cannot finish this task: the full fit must
    monkeypatch.setattr(train_module, "QUICK_ATTEMPT_EPOCHS", 1)
    stream = io.StringIO()
    net2, report2 = train_module.train(spec, case, coll, progress=True, plan=plan,
                                       stream=stream)
    assert "quick fit to the path found no tube in 1 epochs (" in stream.getvalue()
    assert report2.history[0]["epoch"] == 1 and report2.epochs == len(report2.history) > 1
    assert [h["epoch"] for h in report2.history] == list(range(1, report2.epochs + 1))
    assert verify_tube(net2, spec, case).passed
    # training.quick_attempt: false goes straight to the full fit
    case.training["quick_attempt"] = False
    stream = io.StringIO()
    train_module.train(spec, case, coll, progress=True, plan=plan, stream=stream)
    assert "quick fit" not in stream.getvalue()


def test_fit_stops_once_it_already_is_a_tube(tmp_path: Path) -> None:
    """``done`` is asked every DONE_EVERY steps; a yes ends the fit there, a no never does."""
    from pinstt.tube.warm_start import DONE_EVERY

    case, spec = case_2d(tmp_path, f"    epochs: {3 * DONE_EVERY}\n    learning_rate: 0.01\n"
                                   "    waypoints: [{t: 0, at: A}, {t: 8, at: B}]\n")
    coll = make_collocation(spec, case.tube, str(case.path))
    asked: list[int] = []

    def yes_on_second(net) -> bool:  # noqa: ANN001
        asked.append(1)
        return len(asked) == 2

    torch.manual_seed(0)
    report = warm_start(build_network(spec, case), spec, case, coll, done=yes_on_second)
    assert report.epochs == 2 * DONE_EVERY and len(asked) == 2
    torch.manual_seed(0)
    report = warm_start(build_network(spec, case), spec, case, coll, done=lambda net: False)
    assert report.epochs == 3 * DONE_EVERY
