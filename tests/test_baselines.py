"""The comparison baselines on a tiny task: each runs, respects what it claims, and is checked."""

from __future__ import annotations

import numpy as np
import pytest

from pinstt.baselines import cbf, common, gradient, milp, mpc, ours, ppc, schedule
from pinstt.baselines.stl_milp import StlMilp
from pinstt.stl.parser import parse
from pinstt.stl.semantics import robustness

REACH = """signal x, y
horizon 4
region T = corners([0.1, 0.1], [0.5, 0.5])
spec F[0,2] G[0,1] T
"""
AVOID = """signal x, y
horizon 4
region T = corners([0.1, 0.1], [0.5, 0.5])
region O = corners([-0.2, 0.4], [0.0, 0.6])
spec F[0,2] G[0,1] T & G[0,3] !O
"""


def task(text: str = REACH) -> common.Task:
    return common.Task("tiny", parse(text), np.array([-0.3, -0.3]))


def test_milp_plan_is_robust_at_its_samples_and_within_limits() -> None:
    t = task(AVOID)
    p, seconds = milp.plan(t, step=0.5, time_limit=30)
    assert p.status == "Optimal" and seconds > 0
    assert np.max(np.abs(p.u)) <= t.u_max + 1e-9
    # the margin rho is a lower bound of the plan's true robustness at its own step
    assert p.rho > 0
    assert robustness(t.spec, p.x, 0.5) >= p.rho - 1e-6


def test_milp_refuses_what_it_cannot_encode() -> None:
    spec = parse("signal x, y\nhorizon 2\nregion B = ball([0, 0], 0.3)\nspec F[0,1] B\n")
    with pytest.raises(Exception, match="boxes and half-spaces"):
        StlMilp(spec, np.zeros(2), 0.75, 0.5, (-1.5, 1.5))


def test_milp_open_loop_nominal_satisfies_and_mass_changes_the_run() -> None:
    t = task()
    p, s = milp.plan(t, step=0.5, time_limit=30)
    nominal = milp.execute(t, p, s, "nominal", tracked=False)
    heavy = milp.execute(t, p, s, "mass+30%", tracked=False)
    assert nominal.satisfied and nominal.robustness > 0
    assert not np.allclose(nominal.trajectory, heavy.trajectory)


def test_fine_reference_is_the_plants_zero_order_hold() -> None:
    t = task()
    u = np.array([[0.5, -0.25], [-0.5, 0.25]] * 4)
    x_ref, _, u_ref = common.fine_reference(t.x0, np.zeros(2), u, 0.5, t.dt, 400)
    xs, _, _ = common.rollout(t, common.open_loop(u_ref, t.dt), "nominal")
    np.testing.assert_allclose(xs, x_ref, atol=1e-12)


def test_mpc_closed_loop_satisfies_the_reach_task() -> None:
    r = mpc.run(task(), "disturbed", step=0.5, solve_limit=5.0)
    assert r.satisfied and r.max_input <= common.U_MAX + 1e-9


def test_cbf_qp_keeps_the_input_limit_and_satisfies() -> None:
    pytest.importorskip("osqp")
    r = cbf.run(task(), "nominal")
    assert r.max_input <= common.U_MAX + 1e-9
    assert r.satisfied, r.note


def test_ppc_covers_reach_tasks_only_and_satisfies_one() -> None:
    assert ppc.covered(task()) and not ppc.covered(task(AVOID))
    assert ppc.run(task(), "nominal").satisfied


def test_gradient_ascent_improves_robustness() -> None:
    t = task()
    x0 = np.tile(t.x0, (int(round(t.horizon / gradient.STEP)) + 1, 1))
    start = robustness(t.spec, x0, gradient.STEP)
    _, rho, _ = gradient.optimise(t, iterations=150)
    assert rho > start and rho > 0


def test_stt_tube_found_by_z3_and_followed(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("z3")
    from pinstt.baselines import stt

    monkeypatch.setattr(stt, "VMAX", 0.6)   # the tiny task must be reached within 1 s
    monkeypatch.setattr(stt, "SAMPLE", 0.25)
    t = task()
    tube = stt.synthesise(t, degree=4, time_limit=20)
    assert np.allclose(stt._basis(np.array([0.0]), t.horizon, 4)[0] @ tube[0].T, t.x0, atol=1e-5)
    assert stt.run(t, "nominal", tube).satisfied


def test_soft_min_is_a_lower_bound_and_tight_for_spread_values() -> None:
    v = np.array([0.3, -0.1, 0.2])
    assert schedule.soft_min(v, 40.0) <= -0.1
    assert schedule.soft_min(v, 40.0) == pytest.approx(-0.1, abs=np.log(3) / 40)


def test_schedule_orders_reach_tasks_and_keeps_avoid() -> None:
    spec = parse(AVOID)
    pieces = schedule.pieces(spec, np.array([-0.3, -0.3]), (-1.5, 1.5))
    reach = [p for p in pieces if not p.avoid]
    assert len(reach) == 1 and reach[0].t_star == 1.0 and reach[0].t_off == 2.0
    assert [p.avoid for p in pieces].count(True) == 1


def test_stage_seconds_read_from_benchmark_files(tmp_path) -> None:  # noqa: ANN001
    logs = tmp_path / "c" / "logs"
    logs.mkdir(parents=True)
    head = "s\th:m:s\tmax_rss\n"
    (logs / "train.benchmark.tsv").write_text(head + "6.5\t0:00:06\t1\n")
    (logs / "sample.benchmark.tsv").write_text(head + "0.25\t0:00:00\t1\n")
    (logs / "export.benchmark.tsv").write_text(head + "9.0\t0:00:09\t1\n")
    assert ours.stage_seconds("c", tmp_path) == {"export": 9.0, "sample": 0.25, "train": 6.5}
    assert ours.offline_seconds("c", tmp_path) == 6.75


def test_plot_methods_writes_a_labelled_png(tmp_path) -> None:  # noqa: ANN001
    from pinstt.sim.plot import plot_methods
    from pinstt.sim.regions import region_primitives
    from pinstt.stl.roles import region_roles

    spec = parse(AVOID)
    x = np.linspace([-0.3, -0.3], [0.3, 0.3], 50)
    regions = region_primitives(dict(spec.regions), region_roles(spec))
    path = plot_methods([("a", x), ("b", x[::-1])], regions,
                        tmp_path / "m.png", "tiny", spec.layout.components)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_in_process_synthesis_is_the_workflows_own_tube(tmp_path) -> None:  # noqa: ANN001
    """compare_methods times PINSTT's stages in process; that must be the same computation as
    the CLI stages (plan, sample, train --plan, verify): the same weights, certified."""
    import shutil
    from pathlib import Path

    from pinstt.commands.cli import main

    root = Path(__file__).resolve().parents[1]
    shutil.copytree(root / "specs", tmp_path / "specs")
    case, a = str(tmp_path / "specs/stlcg-2.yaml"), tmp_path / "artifacts/stlcg-2"
    for argv in (["plan", "--case", case, "-o", str(a / "plan.npz"), "--quiet"],
                 ["sample", "--case", case, "-o", str(a / "collocation.npz")],
                 ["train", "--case", case, "--collocation", str(a / "collocation.npz"),
                  "--plan", str(a / "plan.npz"), "-o", str(a / "tube.npz"), "--quiet"]):
        assert main(argv) == 0, argv
    result = ours.synthesise("stlcg-2", tmp_path / "specs", tmp_path / "artifacts")
    assert result["certified"] and result["same_tube"] is True
    assert set(result["seconds"]) == {"sample", "plan", "train", "verify"}
    assert result["total"] == pytest.approx(sum(result["seconds"].values()))
