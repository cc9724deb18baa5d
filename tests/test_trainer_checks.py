"""Training ends only with a tube the verifier's own checks certify; failures name their cause."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pinstt.case.config import load_case
from pinstt.certify.collocation import make_collocation
from pinstt.certify.verify import verify_tracking, verify_tube
from pinstt.errors import ConfigError, NoTubeFoundError
from pinstt.stl import parse_file
from pinstt.stl.speed_need import speed_needs
from pinstt.tube import trainer_checks
from pinstt.tube.train import train

SPECS = Path(__file__).parents[1] / "specs"

# a recurrence: every 20 s window holds a visit to A and one to B, 8.5 m apart (surfaces 7.5 m)
RECURRENCE = """signal x, y
horizon 60
region A = ball([0, 0], 0.5)
region B = ball([8.5, 0], 0.5)
spec G[0,40] (F[0,20] A & F[0,20] B)
"""

CONFLICT = """signal x, y
horizon 2
region A = ball([-1, -0.5], 0.2)
region B = ball([-1, -1.5], 0.2)
spec F[1,2] G[0,0] (A & B)
"""


def _case(tmp_path: Path, stl: str, yaml: str, **overrides):  # noqa: ANN202
    (tmp_path / "task.stl").write_text(stl)
    (tmp_path / "task.yaml").write_text("spec: task.stl\n" + yaml)
    case = load_case(tmp_path / "task.yaml", overrides=overrides or None)
    spec = parse_file(case.spec_path)
    return spec, case, make_collocation(spec, case.tube, str(case.path))


def _stlfrag2(tmp_path: Path):  # noqa: ANN202
    yaml = (SPECS / "stlfrag-2.yaml").read_text().replace("spec: stlfrag-2.stl\n", "")
    return _case(tmp_path, (SPECS / "stlfrag-2.stl").read_text(), yaml)


def test_a_tube_that_misses_a_check_by_a_margin_is_trained_on_until_it_passes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A verifier that asks 0.05 m more robustness than training's first tube has (as the
    float32 bound asked of the formation's tube): train raises its target and trains on, and
    the tube it returns passes that stricter check, every tube check and the tracking part."""
    spec, case, coll = _stlfrag2(tmp_path)
    extra = 0.05
    real = verify_tube

    def stricter(net, spec, case, **kw):  # noqa: ANN001, ANN003, ANN202
        v = real(net, spec, case, **kw)
        checks = [replace(c, required=c.required + extra, margin=c.margin - extra,
                          passed=c.margin - extra > 0) if c.name == "stl" else c
                  for c in v.checks]
        return replace(v, checks=checks)

    monkeypatch.setattr("pinstt.certify.verify.verify_tube", stricter)
    net, report = train(spec, case, coll, progress=False)
    rounds = report.certification["rounds"]
    assert rounds[0]["short"][0]["check"] == "stl"  # the first tube missed it ...
    assert rounds[0]["raised"][0]["target"] == "robustness"
    assert rounds[-1]["short"] == [] and len(rounds) >= 2  # ... and training went on
    final = stricter(net.params(), spec, case)
    stl = next(c for c in final.checks if c.name == "stl")
    assert stl.passed and stl.margin >= trainer_checks.ACCEPT_SLACK
    assert final.passed and final.tracking_proven
    assert report.certification == {**report.certification, "passed": True, "tracking": True}


def test_training_checks_the_tube_part_then_tracking_with_the_verifiers_numbers(
        tmp_path: Path) -> None:
    """Training's own run of the checks is the verifier's sound checks, to the bit, on what
    tube.npz stores (all but the falsification search, which only verify runs)."""
    spec, case, coll = _stlfrag2(tmp_path)
    net, report = train(spec, case, coll, progress=False)
    v, short = trainer_checks.candidate_checks(net, spec, case)
    full = verify_tube(net.params(), spec, case)
    assert short == [] and full.passed and full.tracking_proven
    sound = [(c.name, c.margin) for c in full.checks if c.name != "falsification"]
    assert [(c.name, c.margin) for c in v.checks] == sound
    assert "falsification" in {c.name for c in full.checks}
    tube_only = verify_tube(net.params(), spec, case, tracking=False)
    assert {c.part for c in tube_only.checks} == {"tube"}
    joined = verify_tracking(net.params(), spec, case, tube_only)
    assert [(c.name, c.margin) for c in joined.checks] == [(c.name, c.margin) for c in full.checks]


def test_a_check_that_training_cannot_meet_is_no_tube_found_with_what_is_left(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A verifier no tube can satisfy: the rounds end, and the message says which check is still
    short and by how much (no tube is returned)."""
    spec, case, coll = _stlfrag2(tmp_path)
    case.training.update(certify_rounds=2, patience=50)  # a stall ends soon
    real = verify_tube

    def impossible(net, spec, case, **kw):  # noqa: ANN001, ANN003, ANN202
        v = real(net, spec, case, **kw)
        checks = [replace(c, required=c.required + 5.0, margin=c.margin - 5.0, passed=False)
                  if c.name == "stl" else c for c in v.checks]
        return replace(v, checks=checks)

    monkeypatch.setattr("pinstt.certify.verify.verify_tube", impossible)
    with pytest.raises(NoTubeFoundError) as info:
        train(spec, case, coll, progress=False)
    text = str(info.value)
    assert "run(s) of the verifier's checks" in text and "stl (tube part) proves" in text
    assert "against the required 5.001" in text and "short by 4.9" in text
    assert "robustness is worst in the conjunct" in text


def test_no_tube_message_names_the_worst_conjunct_and_window(tmp_path: Path) -> None:
    """Two disjoint regions at once: the message names that conjunct and its window [1, 2] s."""
    yaml = ("system: {model: double_integrator, velocity_limit: 0.9, acceleration_limit: 0.75, "
            "initial_state: [-1, -1]}\ntube: {L_c: 0.5, L_r: 0.1}\n"
            "training: {max_epochs: 600, patience: 100}\n")
    spec, case, coll = _case(tmp_path, CONFLICT, yaml)
    with pytest.raises(NoTubeFoundError) as info:
        train(spec, case, coll, progress=False)
    text = str(info.value)
    assert "robustness is worst in the conjunct F[1, 2] G[0, 0] (A & B)" in text, text
    assert "over t in [1, 2] s" in text
    assert "start from a plan" in text  # no plan was tried here ...


def test_no_tube_message_explains_a_speed_budget_and_never_advises_a_failed_planner(
        tmp_path: Path) -> None:
    """The recurrence needs a round trip of 15 m every 20 s (0.75 m/s); with L_c = 0.5 no
    tube is found, and the message says so, names tube.L_c, and (the planner having found
    none) does not send the user to the planner."""
    yaml = ("system: {model: double_integrator, velocity_limit: 1, acceleration_limit: 0.5, "
            "initial_state: [0, 0]}\ntube: {L_c: 0.5, L_r: 0.05, grid_spacing: 0.25}\n"
            "training: {max_epochs: 300, patience: 60}\n")
    spec, case, coll = _case(tmp_path, RECURRENCE, yaml)
    with pytest.raises(NoTubeFoundError) as info:
        train(spec, case, coll, progress=False, plan_failed=True)
    text = str(info.value)
    assert ("going from A to B and back within 20 s (every window of G[0,40] asks for both) "
            "needs at least 0.75 m/s") in text, text
    assert "(L_c = 0.5): raise tube.L_c" in text
    assert "start from a plan" not in text and "plan or waypoints" not in text
    assert "the planner found no plan for this task" in text


def test_speed_needs_read_off_the_formula() -> None:
    """x0 to a goal by its deadline, two visits of one conjunction, and a recurrence's round trip."""
    from pinstt.stl import parse

    spec = parse(RECURRENCE.replace("spec G[0,40] (F[0,20] A & F[0,20] B)",
                                    "spec G[0,40] (F[0,20] A & F[0,20] B) & F[0,10] G[0,5] B"))
    needs = {n.what: n.speed for n in speed_needs(spec, np.array([0.0, -3.0]))}
    round_trip = "going from A to B and back within 20 s (every window of G[0,40] asks for both)"
    assert needs[round_trip] == pytest.approx(2 * 7.5 / 20)
    assert needs["reaching B from the start by t = 10 s"] == pytest.approx(
        (np.hypot(8.5, 3.0) - 0.5) / 10)
    short = parse(RECURRENCE.replace("G[0,40]", "G[0,10]"))  # windows shorter than the span
    needs = {n.what: n.speed for n in speed_needs(short, np.array([0.0, 0.0]))}
    assert needs["going between A and B within 20 s"] == pytest.approx(7.5 / 20)


def test_agent_count_against_the_spec_is_checked_first(tmp_path: Path) -> None:
    """``agents: 5`` with a 6-agent spec: the error names system.agents and the spec's count."""
    from pinstt.pipeline.preflight import load_case_and_spec

    names = ", ".join(f"a{i}" for i in range(6))
    (tmp_path / "task.stl").write_text(f"agents {names} : x, y\nhorizon 10\n"
                                       "region Goal = ball([5, 5], 1)\nspec F[0,10] a0 in Goal\n")
    x0 = [[float(i), 0.0] for i in range(5)]
    (tmp_path / "task.yaml").write_text(
        "spec: task.stl\nsystem: {model: multi_agent, agents: 5, dim: 2, velocity_limit: 1, "
        f"acceleration_limit: 1, initial_state: {sum(x0, [])}}}\n")
    with pytest.raises(ConfigError, match=r"key 'system.agents' is 5 but the spec .* declares 6 "
                                          r"agent\(s\) \(a0, a1, a2, a3, a4, a5\)"):
        load_case_and_spec(tmp_path / "task.yaml")


def test_checks_against_the_tolerance_keep_what_it_could_rise_by_elsewhere() -> None:
    """The tolerance is 1.05 x the proven float32 bound, to three digits: a bound a last bit
    higher on another machine can round it up a step, which stl and start must keep in hand."""
    from types import SimpleNamespace

    from pinstt.certify.checks import CheckResult

    def verification(bound: float, stl_margin: float) -> SimpleNamespace:
        f32 = CheckResult("float32", "", True, 0.0, bound, 0.0, {}, {"declared": 1e-3})
        stl = CheckResult("stl", "", True, 0.0, 0.0, stl_margin)
        return SimpleNamespace(checks=[f32, stl])

    assert trainer_checks.tolerance_jump(verification(5e-4, 0.0)) == 0.0  # the declared one holds
    edge = 1.0049999e-3 / 1.05  # 1.05 x bound rounds down to 1.00e-3, a hair more to 1.01e-3
    assert trainer_checks.tolerance_jump(verification(edge, 0.0)) == pytest.approx(1e-5)
    [short] = trainer_checks.shortfalls(verification(edge, 5e-6), "tube")
    assert short.name == "stl" and short.amount == pytest.approx(1e-5 + 1e-6 - 5e-6)
    assert trainer_checks.shortfalls(verification(edge, 2e-5), "tube") == []


def test_design_prints_every_value_in_use_and_the_speed_the_task_needs(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Stated and derived values alike, each marked; the recurrence's round trip against L_c."""
    import json
    import re

    from pinstt.commands.cli import main

    yaml = ("system: {model: double_integrator, velocity_limit: 1, acceleration_limit: 0.5, "
            "initial_state: [0, 0]}\ntube: {L_c: 0.5}\n")
    _case(tmp_path, RECURRENCE, yaml)
    assert main(["design", "--case", str(tmp_path / "task.yaml")]) == 0
    out = capsys.readouterr().out
    for key, source in (("tube.L_c", "stated"), ("tube.L_r", "derived"),
                        ("tube.grid_spacing", "derived"), ("tube.width", "derived"),
                        ("tube.depth", "derived"), ("controller.p_v", "derived")):
        assert re.search(rf"^  {re.escape(key)} .* {source} ", out, re.M), (key, out)
    assert ("speed the task needs: going from A to B and back within 20 s (every window of "
            "G[0,40] asks for both) needs at least 0.75 m/s (15 m in 20 s): MORE than what "
            "training lets the centre move, (1 - rate_margin)·L_c = 0.45 m/s") in out
    assert main(["design", "--case", str(tmp_path / "task.yaml"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {r["key"] for r in d["values"]} >= {"tube.L_c", "tube.L_r", "tube.grid_spacing"}
    assert d["speed_needs"][0]["speed"] == pytest.approx(0.75)


def test_a_tracking_part_that_stays_short_leaves_the_certified_tube(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """When only the tracking part is still short after the rounds, the last tube whose tube
    part held is written, marked tracking not proven (verify reports it), never 'no tube'."""
    spec, case, coll = _stlfrag2(tmp_path)
    case.training.update(certify_rounds=1, patience=50)  # a stall ends soon
    real = verify_tracking

    def never(net, spec, case, tube_part):  # noqa: ANN001, ANN202
        v = real(net, spec, case, tube_part)
        checks = [replace(c, margin=-1.0, passed=False) if c.name == "feas1" else c
                  for c in v.checks]
        return replace(v, checks=checks)

    monkeypatch.setattr("pinstt.certify.verify.verify_tracking", never)
    net, report = train(spec, case, coll, progress=False)
    cert = report.certification
    assert cert["passed"] is True and cert["tracking"] is False
    assert all(r["short"][0]["check"] == "feas1" for r in cert["rounds"]) and cert["why"]
    assert any("feas1 (tracking part)" in x for x in cert["left"])
    assert cert["rounds"][0]["raised"][0]["target"] == "tracking_speed"
    assert verify_tube(net.params(), spec, case).passed  # the tube written is certified
