"""The planner (pinstt/plan): encoding on small tasks, soundness of what it returns, refusals,
the CLI and plan.npz. Every plan returned must have positive pinstt robustness when sampled,
and respect the limits it claims."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from pinstt.commands.cli import main
from pinstt.errors import ConfigError, InfeasibleError, PlanNotFoundError, SpecError
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.plan import geometry, timing
from pinstt.plan.milp import Solution
from pinstt.plan.search import plan, planned_tries
from pinstt.plan.store import read_plan
from pinstt.stl import ir
from pinstt.stl.semantics import predicate_values, robustness

SETTINGS = """\
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 2.0
  initial_state: {x0}
tube: {{L_c: 1.0, L_r: 0.1}}
plan: {{time_limit: 10}}
"""

REACH_AVOID = """signal x, y
horizon 20
region Goal = corners([4, -0.5], [5, 0.5])
region Wall = corners([2, -2], [2.5, 2])
spec F[0,18] G[0,2] Goal & G[0,20] !Wall
"""

EITHER_OR = """signal x, y
horizon 20
region A = corners([0, 3], [1, 4])
region B = corners([3, -4], [4, -3])
region Goal = corners([5, -0.5], [6, 0.5])
region O = corners([2, -1], [3, 1])
spec (F[0,12] G[0,1] A | F[0,12] G[0,1] B) & F[0,20] Goal & G[0,20] !O
"""

SEQUENCE = """signal x, y
horizon 20
region A = corners([2, 0], [3, 1])
region B = corners([2, 3], [3, 4])
region C = corners([-1, 3], [0, 4])
spec F[0,6] A & F[6,12] B & F[12,18] C
"""

UNTIL = """signal x, y
horizon 20
region Key  = corners([-3, 2], [-2, 3])
region Door = corners([1.5, -1], [2, 1])
region Goal = corners([3, -0.5], [4, 0.5])
spec (!Door) U[0,19] Key & F[0,19] G[0,1] Goal
"""


def make_case(tmp_path: Path, spec: str, x0: str = "[0, 0]", extra: str = "") -> tuple:
    (tmp_path / "task.stl").write_text(spec)
    (tmp_path / "task.yaml").write_text(SETTINGS.format(x0=x0) + extra)
    return load_case_and_spec(tmp_path / "task.yaml")


def limits_hold(result) -> None:  # noqa: ANN001
    """Finite differences of the sampled plan stay within the limits it claims."""
    dt = result.dt
    vel = np.diff(result.x, axis=0) / dt
    acc = np.diff(result.v, axis=0) / dt
    assert np.all(np.abs(vel) <= result.vmax + 1e-6)
    assert np.all(np.abs(acc) <= result.amax * (1 + 1e-6) + 1e-9)
    assert np.all(result.peak_velocity <= result.vmax * (1 + 1e-6))
    assert np.all(result.peak_acceleration <= result.amax * (1 + 1e-6))


@pytest.mark.parametrize("text", [REACH_AVOID, EITHER_OR, SEQUENCE, UNTIL],
                         ids=["reach-avoid", "either-or", "sequence", "until"])
def test_small_tasks_get_a_satisfying_plan(tmp_path: Path, text: str) -> None:
    case, spec = make_case(tmp_path, text)
    result = plan(spec, case)
    assert result.robustness > 0
    # independent of the planner's own check: robustness at half the check step
    fine = np.arange(int(round(spec.horizon / (result.dt / 2))) + 1) * result.dt / 2
    x, _, _ = timing.sample(result.knot_times, result.knots, result.kappa, fine)
    assert float(robustness(spec, x, result.dt / 2)) >= 0.9 * result.floor
    assert np.allclose(result.x[0], [0, 0]) and np.allclose(result.v[0], 0)
    limits_hold(result)


def test_dwelling_on_a_witness_costs_no_time() -> None:
    """stlcg-1 (two 5 s stays, 15 s windows) fits only if a segment that holds still may be
    shorter than the acceleration time kappa: the encoding with a minimum duration on every
    segment found no plan."""
    case, spec = load_case_and_spec(Path(__file__).resolve().parents[1] / "specs/stlcg-1.yaml")
    result = plan(spec, case)
    fine = np.arange(int(round(spec.horizon / (result.dt / 2))) + 1) * result.dt / 2
    x, _, _ = timing.sample(result.knot_times, result.knots, result.kappa, fine)
    assert float(robustness(spec, x, result.dt / 2)) >= 0.9 * result.floor > 0
    limits_hold(result)
    still = np.all(np.abs(np.diff(result.knots, axis=0)) <= 1e-9, axis=1)
    assert np.any(still & (np.diff(result.knot_times) < result.kappa))


def test_the_wall_is_avoided_not_crossed(tmp_path: Path) -> None:
    case, spec = make_case(tmp_path, REACH_AVOID)
    result = plan(spec, case)
    wall = [p for p in ir.predicates(spec.formula) if getattr(p, "name", "") == "Wall"][0]
    inside = predicate_values(__import__("pinstt.stl.backend", fromlist=["NUMPY"]).NUMPY, wall,
                              spec.layout, result.x)
    assert np.max(inside) <= -result.floor + 1e-6   # the straight line would cross it
    assert np.max(np.abs(result.x[:, 1])) > 2.0       # it goes around the wall's end


def test_until_visits_the_key_before_the_door(tmp_path: Path) -> None:
    case, spec = make_case(tmp_path, UNTIL)
    result = plan(spec, case)
    key = np.all((result.x >= [-3, 2]) & (result.x <= [-2, 3]), axis=1)
    door = np.all((result.x >= [1.5, -1]) & (result.x <= [2, 1]), axis=1)
    assert key.any()
    assert not door.any() or np.argmax(key) < np.argmax(door)


def test_ball_polytopes_are_sound() -> None:
    rng = np.random.default_rng(0)
    for dim in (2, 3):
        dirs, gamma = geometry.norm_directions(dim)
        u = rng.normal(size=(20000, dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        assert np.all(np.max(u @ dirs.T, axis=1) >= gamma - 1e-9)
    layout = ir.SignalLayout(("x", "y", "z"))
    atoms = geometry.Atoms(layout)
    ball = ir.InRegion("B", ir.Ball((1.0, 0.0, 0.0), 0.5))
    pts = rng.uniform(-1, 2, size=(20000, 3))
    from pinstt.stl.backend import NUMPY

    h = predicate_values(NUMPY, ball, layout, pts)
    for positive in (True, False):
        cnf = atoms.predicate(ball, positive, 0.1)
        ok = np.all([np.any([np.all(pts @ p.A.T <= p.b, axis=1) for p in clause], axis=0)
                     for clause in cnf], axis=0)
        assert ok.any()
        assert np.all(h[ok] >= 0.1 - 1e-9) if positive else np.all(h[ok] <= -0.1 + 1e-9)


def test_trapezoid_meets_the_limits_it_is_built_for() -> None:
    times, points = np.array([0.0, 3.0, 3.5]), np.array([[0.0], [2.0], [2.1]])
    vmax, amax = 1.0, 2.0
    kappa = vmax / amax
    t = np.linspace(0, 3.5, 35001)
    x, v, a = timing.sample(times, points, kappa, t)
    assert x[0, 0] == 0 and abs(x[30000, 0] - 2.0) < 1e-9 and abs(x[-1, 0] - 2.1) < 1e-9
    assert np.max(np.abs(v)) <= vmax + 1e-9 and np.max(np.abs(a)) <= amax + 1e-9
    assert abs(v[30000, 0]) < 1e-9


def test_negated_until_is_refused_by_name(tmp_path: Path) -> None:
    case, spec = make_case(tmp_path, "signal x, y\nhorizon 10\nregion A = ball([1, 0], 0.5)\n"
                                     "region B = ball([3, 0], 0.5)\nspec !(A U[0,10] B)\n")
    with pytest.raises(SpecError, match="negated until"):
        plan(spec, case)


def test_missing_acceleration_limit_is_refused(tmp_path: Path) -> None:
    (tmp_path / "task.stl").write_text(SEQUENCE)
    (tmp_path / "task.yaml").write_text("system: {model: double_integrator, velocity_limit: 1, "
                                        "initial_state: [0, 0]}\ntube: {L_c: 1, L_r: 0.1}\n")
    with pytest.raises(ConfigError, match="acceleration_limit"):  # refused on load (preflight)
        load_case_and_spec(tmp_path / "task.yaml")


def test_bad_plan_settings_name_the_key(tmp_path: Path) -> None:
    case, spec = make_case(tmp_path, SEQUENCE)
    case.data["plan"] = {"segmnts": 3}
    with pytest.raises(ConfigError, match="plan"):
        plan(spec, case)


def test_unreachable_goal_is_proven_infeasible_by_the_reachability_bound(tmp_path: Path,
                                                                         monkeypatch) -> None:  # noqa: ANN001
    case, spec = make_case(tmp_path, "signal x, y\nhorizon 4\nregion Far = ball([30, 0], 0.5)\n"
                                     "spec F[0,4] Far\n")
    monkeypatch.setattr("pinstt.plan.milp.Model.solve", lambda *a, **k: pytest.fail("solved"))
    with pytest.raises(InfeasibleError, match=r"proof: the reachability bound at "
                                              r"system\.velocity_limit") as err:
        plan(spec, case)  # refused before any MILP: 30 m away at sqrt(2) m/s for 4 s
    assert err.value.exit_code == 3 and "1.414 m/s" in str(err.value)


def test_an_infeasible_encoding_is_no_plan_found_not_a_proof(tmp_path: Path) -> None:
    # two disjoint boxes at once: the reach set touches both, so there is no proof, yet no
    # path of the encoding can be in both
    case, spec = make_case(tmp_path, "signal x, y\nhorizon 4\n"
                                     "region A = corners([1, 0], [1.5, 0.5])\n"
                                     "region B = corners([1, 1], [1.5, 1.5])\n"
                                     "spec F[2,4] (A & B)\n")
    with pytest.raises(PlanNotFoundError, match="not a proof that the task itself is "
                                                "infeasible") as err:
        plan(spec, case)
    assert err.value.exit_code == 6 and "encodings are infeasible" in str(err.value)


def test_a_solver_time_out_is_no_plan_found(tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    case, spec = make_case(tmp_path, SEQUENCE)
    monkeypatch.setattr("pinstt.plan.milp.Model.solve",
                        lambda self, *a, **k: Solution("unknown", None, 0.1, "Time limit reached"))
    with pytest.raises(PlanNotFoundError, match="no plan found within 10 s") as err:
        plan(spec, case)
    assert err.value.exit_code == 6


def test_cli_writes_plan_npz_and_log(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    make_case(tmp_path, REACH_AVOID)
    out = tmp_path / "a" / "plan.npz"
    assert main(["plan", "--case", str(tmp_path / "task.yaml"), "-o", str(out), "--quiet"]) == 0
    stored, meta = read_plan(out)
    assert meta["kind"] == "plan" and meta["inputs"]["spec"]["sha256"]
    assert stored.robustness > 0 and meta["robustness"] == stored.robustness
    assert out.with_suffix(".mcap").exists()
    assert "robustness of the sampled plan +" in capsys.readouterr().out
    bad = tmp_path / "far"
    bad.mkdir()
    make_case(bad, "signal x, y\nhorizon 4\nregion Far = ball([30, 0], 0.5)\nspec F[0,4] Far\n")
    assert main(["plan", "--case", str(bad / "task.yaml"), "-o", str(bad / "plan.npz"),
                 "--quiet"]) == 3
    assert not (bad / "plan.npz").exists()
    json.dumps(meta)


def test_warm_start_plan_needs_the_plan(tmp_path: Path) -> None:
    from pinstt.certify.collocation import make_collocation
    from pinstt.tube.train import build_network
    from pinstt.tube.warm_start import plan_radius, warm_start

    case, spec = make_case(tmp_path, SEQUENCE, extra="training: {warm_start: plan}\n")
    coll = make_collocation(spec, case.tube, str(case.path))
    with pytest.raises(ConfigError, match="pinstt train --plan"):
        warm_start(build_network(spec, case), spec, case, coll)
    assert plan_radius(0.2, {"r_min": 0.05}) == pytest.approx(0.1)
    assert plan_radius(0.02, {"r_min": 0.05}) == pytest.approx(0.06)
    assert plan_radius(0.2, {"r_min": 0.05, "r_max": 0.08}) == pytest.approx(0.072)


def test_cli_reports_each_solve_as_a_progress_line(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    make_case(tmp_path, REACH_AVOID)
    assert main(["plan", "--case", str(tmp_path / "task.yaml"), "-o", str(tmp_path / "p.npz")]) == 0
    err = capsys.readouterr().err
    case, spec = load_case_and_spec(tmp_path / "task.yaml")
    tries = planned_tries(spec, case)
    assert re.search(rf"^plan: 1/{tries} solves \(\d+ %\), [\d.]+ s, ETA \d+ s; \d+ segments, "
                     r"floor [\d.e-]+: \w+", err, re.M), err


def test_optional_plan_records_none_and_train_starts_cold(tmp_path: Path, monkeypatch,
                                                          capsys) -> None:  # noqa: ANN001
    """``pinstt plan --optional``: no plan found is a plan.npz saying so (exit 0); train given
    it starts without a warm start, and a case that asks for the plan refuses it."""
    from pinstt.plan.store import plan_found

    make_case(tmp_path, SEQUENCE)
    monkeypatch.setattr("pinstt.plan.milp.Model.solve",
                        lambda self, *a, **k: Solution("unknown", None, 0.1, "Time limit reached"))
    out = tmp_path / "plan.npz"
    case = str(tmp_path / "task.yaml")
    assert main(["plan", "--case", case, "-o", str(out), "--quiet"]) == 6
    assert main(["plan", "--case", case, "-o", str(out), "--quiet", "--optional"]) == 0
    assert not plan_found(out) and read_plan(out)[0] is None
    assert "no plan" in capsys.readouterr().out
    coll = tmp_path / "coll.npz"
    assert main(["sample", "--case", case, "-o", str(coll)]) == 0
    called = []

    class Stop(Exception):
        pass

    def fake_train(spec, case, coll, **kw):  # noqa: ANN001, ANN003, ANN202
        called.append(kw["plan"])
        raise Stop

    monkeypatch.setattr("pinstt.commands.train.train", fake_train)
    with pytest.raises(Stop):
        main(["train", "--case", case, "--collocation", str(coll), "-o", str(tmp_path / "t.pt"),
              "--plan", str(out), "--quiet"])
    assert called == [None]  # no plan: a cold start
    (tmp_path / "task.yaml").write_text((tmp_path / "task.yaml").read_text()
                                        + "training: {warm_start: plan}\n")
    assert main(["sample", "--case", case, "-o", str(coll)]) == 0
    assert main(["train", "--case", case, "--collocation", str(coll), "-o",
                 str(tmp_path / "t.pt"), "--plan", str(out), "--quiet"]) == 2


def test_which_cases_start_from_the_plan() -> None:
    """The workflow's rule and the in-process benchmark share one reading of the settings."""
    from pinstt.plan.uses import plan_by_default, plan_stated, uses_plan

    point = {"system": {"model": "double_integrator"}}
    assert plan_by_default(point) and not plan_stated(point) and uses_plan(point)
    stated = {"system": {"model": "franka"}, "training": {"warm_start": "plan"}}
    assert plan_stated(stated) and not plan_by_default(stated) and uses_plan(stated)
    waypoints = {"system": {"model": "multi_agent"}, "training": {"warm_start": {"waypoints": []}}}
    assert not uses_plan(waypoints)
    assert not uses_plan({"system": {"model": "franka"}})


def test_optional_plan_still_stops_on_a_proof_of_infeasibility(tmp_path: Path) -> None:
    """``--optional`` covers "no plan found", never a proof: an unreachable task exits 3 (the
    workflow stops before train), writes no plan.npz, and its log says why (never empty)."""
    from pinstt.sim.mcap_log import read_topics

    make_case(tmp_path, "signal x, y\nhorizon 4\nregion Far = ball([30, 0], 0.5)\nspec F[0,4] Far\n")
    out, log = tmp_path / "plan.npz", tmp_path / "plan.mcap"
    assert main(["plan", "--case", str(tmp_path / "task.yaml"), "-o", str(out), "--log", str(log),
                 "--quiet", "--optional"]) == 3
    assert not out.exists() and log.stat().st_size > 0
    outcome = [m for _, m in read_topics(log, ["/plan/outcome"])["/plan/outcome"]]
    assert outcome and outcome[0]["outcome"] == "infeasible"
    assert "reachability bound" in outcome[0]["message"] and outcome[0]["solves"] == 0


SLOW_TOUR = """signal x, y
horizon 80
region A = corners([4, -0.5], [5, 0.5])
region B = corners([4, 4], [5, 5])
region O = corners([2, 1.5], [3, 2.5])
spec F[0,40] A & F[40,80] B & G[0,80] !O
"""


def test_a_rest_to_rest_plan_uses_the_time_it_has(tmp_path: Path) -> None:
    """A tour that needs about 0.15 m/s gets moves well below the limits (the tube fitted to a
    plan moving at its acceleration limit overshoots the tracking proof's budget), and the
    slowed plan still satisfies the task with its floor."""
    case, spec = make_case(tmp_path, SLOW_TOUR)
    result = plan(spec, case)
    assert result.encoding == "rest" and result.robustness >= 0.9 * result.floor > 0
    limits_hold(result)
    assert np.all(result.peak_velocity <= 0.5 * result.vmax)
    assert np.all(result.peak_acceleration <= 0.5 * result.amax)
