"""`pinstt simulate` / `pinstt plot` through a real verified.onnx: the closed loop stays in
the certified tube, respects |u| <= ubar and satisfies the task, nominal and worst case."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pinstt.commands.cli import main
from pinstt.sim.mcap_log import read_topics


def _verified(yml: Path, out: Path) -> Path:
    assert main(["sample", "--case", str(yml), "-o", str(out / "c.npz")]) == 0
    assert main(["train", "--case", str(yml), "--collocation", str(out / "c.npz"),
                 "-o", str(out / "tube.npz"), "--quiet"]) == 0
    assert main(["verify", "--case", str(yml), "--tube", str(out / "tube.npz"),
                 "-o", str(out / "cert.json")]) == 0
    assert main(["export", "--case", str(yml), "--tube", str(out / "tube.npz"), "--certificate", str(out / "cert.json"),
                 "-o", str(out / "verified.onnx")]) == 0
    return out / "verified.onnx"


def _simulate(yml: Path, onnx: Path, scenario: str, out: Path, *extra: str) -> dict:
    mcap = out / "sim" / f"{scenario}.mcap"
    assert main(["simulate", "--case", str(yml), "--tube", str(onnx), "--scenario", scenario,
                 "-o", str(mcap), *extra]) == 0
    return json.loads(mcap.with_suffix(".json").read_text())["summary"]


def _assert_guarantees(summary: dict) -> None:
    assert summary["tube"]["exits"] == 0 and summary["tube"]["min_margin"] > 0
    assert summary["input"]["violations"] == 0 and summary["input"]["max_abs_over_limit"] <= 1.0
    assert summary["stl"]["unsatisfied"] == 0 and summary["stl"]["min_robustness"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["nominal", "worst_case"])
def test_quadrotor_closed_loop_through_verified_onnx(case_copy, tmp_path, scenario) -> None:
    yml = case_copy("quadrotor")
    onnx = _verified(yml, tmp_path)
    _assert_guarantees(_simulate(yml, onnx, scenario, tmp_path))


def test_benchmark_closed_loop_monte_carlo_and_plot(case_copy, tmp_path) -> None:
    yml = case_copy("stlfrag-2")
    onnx = _verified(yml, tmp_path)
    summary = _simulate(yml, onnx, "disturbed", tmp_path, "--rollouts", "20")
    assert summary["rollouts"] == 20
    _assert_guarantees(summary)
    # the guarantee was checked over continuous time against the float64 network
    cont = summary["continuous"]
    assert cont["method"] == "sub-sampled" and cont["substeps"] == 8
    assert cont["tube"]["exits"] == 0 and cont["tube"]["continuous_lower_bound"] > 0
    assert cont["funnel"]["rollouts_outside"] == 0 and cont["float32"]["within"] is True
    assert summary["guarantee"]["covered_by_proof"] and "interior times" in summary["guarantee"]["checked"]
    mcap = tmp_path / "sim" / "disturbed.mcap"
    topics = read_topics(mcap)
    assert {"/state", "/control", "/tube", "/margin", "/funnel", "/scene"} <= set(topics)
    assert main(["plot", str(mcap), "-o", str(tmp_path / "fig")]) == 0
    assert sorted(p.name for p in (tmp_path / "fig").glob("*.png"))


def test_inspect_states_the_start_set(case_copy, tmp_path, capsys) -> None:
    yml = case_copy("stlfrag-2")
    onnx = _verified(yml, tmp_path)
    capsys.readouterr()
    for artifact in (tmp_path / "cert.json", onnx):
        assert main(["inspect", str(artifact)]) == 0
        out = capsys.readouterr().out
        assert "start set (proven): ||x_k(0) - c_k(0)|| <=" in out, out
        assert "the declared x0, v0 lie inside" in out, out
    cert = json.loads((tmp_path / "cert.json").read_text())
    start = cert["tracking"]["start_set"]
    assert start["z_max"] >= max(start["declared_start"]["z0"])  # x0 lies inside
    assert all(e <= m for e, m in zip(start["declared_start"]["e_v0"], start["e_max"]))


def test_unknown_scenario_is_refused(case_copy, tmp_path, capsys) -> None:
    yml = case_copy("stlfrag-2")
    onnx = tmp_path / "missing.onnx"
    code = main(["simulate", "--case", str(yml), "--tube", str(onnx), "--scenario", "nope",
                 "-o", str(tmp_path / "x.mcap")])
    assert code == 2 and "no scenario 'nope'" in capsys.readouterr().err
