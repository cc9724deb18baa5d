"""Sweeps: the sweep file, variant derivation (pinstt derive) and the results table (sweep-report)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from pinstt.case.config import load_case
from pinstt.case.variant import apply_assignments, derive_case
from pinstt.commands.cli import main
from pinstt.errors import ConfigError
from pinstt.pipeline.sweep import load_sweep, overrides, to_text, to_tsv, variant_row

ROOT = Path(__file__).resolve().parents[1]

SWEEP = """\
cases: [quadrotor, stlfrag-2]
seeds: [0, 1]
lipschitz: [[1.0, 0.5], [0.9, 0.4]]
monte_carlo: {scenario: {quadrotor: random, stlfrag-2: disturbed}, batches: 2, rollouts: 5}
"""


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def test_variants_are_the_product_of_cases_seeds_and_rates(tmp_path: Path) -> None:
    sweep = load_sweep(write(tmp_path / "s.yaml", SWEEP))
    assert len(sweep.variants) == 8
    assert sweep.variants[0].name == "quadrotor-s0-Lc1-Lr0.5"
    assert sweep.variants[-1].name == "stlfrag-2-s1-Lc0.9-Lr0.4"
    assert sweep.batch_names() == ["mc-0", "mc-1"]
    assert sweep.variant("stlfrag-2-s0-Lc1-Lr0.5").base == "stlfrag-2"
    with pytest.raises(ConfigError, match="no variant 'nope'"):
        sweep.variant("nope")


@pytest.mark.parametrize("text, key", [
    ("cases: [quadrotor]\nseeds: [0]\n", "(top level)"),
    ("cases: [quadrotor]\nseeds: [-1]\nlipschitz: [[1, 0.5]]\n", "seeds.0"),
    ("cases: [quadrotor]\nseeds: [0]\nlipschitz: [[1, 0]]\n", "lipschitz.0.1"),
    ("cases: [quadrotor]\nseeds: [0]\nlipschitz: [[1, 0.5]]\nmonte_carlo: {batches: 2}\n",
     "monte_carlo"),
])
def test_a_bad_sweep_file_is_refused_naming_the_key(tmp_path: Path, text: str, key: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(f"key '{key}'")):
        load_sweep(write(tmp_path / "s.yaml", text))


def test_a_case_without_a_monte_carlo_scenario_is_refused(tmp_path: Path) -> None:
    text = SWEEP.replace("{quadrotor: random, stlfrag-2: disturbed}", "{quadrotor: random}")
    with pytest.raises(ConfigError, match="no scenario for stlfrag-2"):
        load_sweep(write(tmp_path / "s.yaml", text))


def test_overrides_split_the_monte_carlo_campaign_into_seeded_batches(tmp_path: Path) -> None:
    sweep = load_sweep(write(tmp_path / "s.yaml", SWEEP))
    variant = sweep.variants[3]  # quadrotor, seed 1, (0.9, 0.4)
    sets = overrides(sweep, variant, {"random": {"disturbance": "random", "bound": 0.3, "seed": 1}})
    assert sets[:4] == ["training.seed=1", "tube.L_c=0.9", "tube.L_r=0.4", "simulation.rollouts=5"]
    batches = [json.loads(s.split("=", 1)[1]) for s in sets[4:]]
    assert [b["seed"] for b in batches] == [1, 2] and all(b["bound"] == 0.3 for b in batches)
    with pytest.raises(ConfigError, match="has no scenario 'random'"):
        overrides(sweep, variant, {"nominal": {}})


def test_assignments_set_nested_keys_and_refuse_a_scalar_on_the_way() -> None:
    raw = {"tube": {"L_c": 1.0}, "description": "x"}
    out = apply_assignments(raw, ["tube.L_c=0.8", "scenarios.mc-0={disturbance: none}"])
    assert out["tube"]["L_c"] == 0.8 and out["scenarios"]["mc-0"] == {"disturbance": "none"}
    assert raw["tube"]["L_c"] == 1.0  # the base is not changed
    with pytest.raises(ConfigError, match="'description' is not a mapping"):
        apply_assignments(raw, ["description.x=1"])
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        apply_assignments(raw, ["tube.L_c"])


def test_derive_writes_a_valid_case_with_its_spec_beside_it(tmp_path: Path) -> None:
    out = tmp_path / "v" / "quad-v.yaml"
    case = derive_case(ROOT / "specs/quadrotor.yaml", ["tube.L_c=0.9", "training.seed=3"], out)
    assert case.name == "quad-v" and case.spec_path == out.with_suffix(".stl")
    assert out.with_suffix(".stl").read_text() == (ROOT / "specs/quadrotor.stl").read_text()
    again = load_case(out)
    assert again.tube["L_c"] == 0.9 and again.training["seed"] == 3
    assert again.tube["L_r"] == 0.5  # everything else as in the base
    assert "--set tube.L_c=0.9" in out.read_text().splitlines()[1]


def test_derive_cli_refuses_invalid_settings_and_leaves_nothing(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "bad.yaml"
    rc = main(["derive", "--case", str(ROOT / "specs/quadrotor.yaml"), "--set", "tube.L_c=-1",
               "-o", str(out)])
    assert rc == 2 and "key 'tube.L_c'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def fake_variant(root: Path, name: str, *, passed: bool = True, proven: bool = True,
                 batches: int = 2) -> None:
    """The files a built variant leaves: certificate, benchmarks, Monte Carlo summaries."""
    folder = root / name
    checks = [{"name": "speed", "part": "tube", "margin": 0.1},
              {"name": "stl", "part": "tube", "margin": 0.05 if passed else -0.01},
              {"name": "feas1", "part": "tracking", "margin": -1.0}]
    write(folder / "certificate.json", json.dumps(
        {"passed": passed, "checks": checks, "tracking": {"proven": proven}}))
    for stage, seconds in (("sample", 1.5), ("train", 3.25), ("verify", 2.0), ("export", 1.0)):
        write(folder / "logs" / f"{stage}.benchmark.tsv", f"s\th:m:s\n{seconds}\t0:00:0{int(seconds)}\n")
    for k in range(batches):
        summary = {"rollouts": 5, "stl": {"satisfied_count": 5 - k},
                   "tube": {"exits": k, "min_margin": 0.02 - 0.01 * k},
                   "input": {"max_abs_over_limit": 0.5 + k / 10},
                   "guarantee": {"violated": False}}
        write(folder / "sim" / f"mc-{k}.json", json.dumps({"meta": {}, "summary": summary}))


def test_rows_read_certificates_benchmarks_and_batches(tmp_path: Path) -> None:
    sweep = load_sweep(write(tmp_path / "s.yaml", SWEEP))
    root = tmp_path / "artifacts"
    fake_variant(root, sweep.variants[0].name)
    fake_variant(root, sweep.variants[1].name, passed=False, proven=False, batches=1)
    (root / sweep.variants[2].name / "logs").mkdir(parents=True)
    write(root / sweep.variants[2].name / "collocation.npz", "")
    write(root / sweep.variants[2].name / "logs" / "train.log", "infeasible\n")
    ok, failed, stopped = (variant_row(sweep, v, root) for v in sweep.variants[:3])
    assert ok["status"] == "ok" and ok["certified"] and ok["tracking_proven"]
    assert ok["synthesis_s"] == 7.75 and ok["train_s"] == 3.25
    assert ok["stl_margin"] == 0.05 and ok["worst_tube_check"] == "stl"
    assert ok["mc_batches"] == "2/2" and ok["mc_rollouts"] == 10 and ok["mc_satisfied"] == 9
    assert ok["mc_tube_exits"] == 1 and ok["mc_min_tube_margin"] == pytest.approx(0.01)
    assert ok["mc_max_u_ratio"] == pytest.approx(0.6) and ok["mc_broken"] == 0
    assert not failed["certified"] and failed["worst_tube_margin"] == -0.01
    assert failed["mc_batches"] == "1/2"
    assert stopped["status"] == "failed at train" and not stopped["certified"]
    missing = variant_row(sweep, sweep.variants[4], root)
    assert missing["status"] == "not built from sample on"


def test_the_table_as_tsv_and_text(tmp_path: Path) -> None:
    sweep = load_sweep(write(tmp_path / "s.yaml", SWEEP))
    root = tmp_path / "artifacts"
    for v in sweep.variants[:2]:
        fake_variant(root, v.name)
    rows = [variant_row(sweep, v, root) for v in sweep.variants]
    tsv = to_tsv(rows).splitlines()
    assert len(tsv) == 9 and tsv[0].split("\t")[:3] == ["variant", "case", "seed"]
    assert tsv[1].split("\t")[6:8] == ["yes", "yes"]
    text = to_text(rows)
    assert text.splitlines()[-1] == "8 variants: 2 certified, 2 with tracking proven, 6 failed or not built"


def test_sweep_report_cli_writes_the_table_and_prints_it(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    sweep_file = write(tmp_path / "s.yaml", SWEEP)
    root = tmp_path / "artifacts"
    for v in load_sweep(sweep_file).variants:
        fake_variant(root, v.name)
    out = tmp_path / "results.tsv"
    assert main(["sweep-report", "--sweep", str(sweep_file), "--root", str(root), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "8 variants: 8 certified" in printed and f"table: {out}" in printed
    assert len(out.read_text().splitlines()) == 9
    assert main(["sweep-report", "--sweep", str(tmp_path / "missing.yaml")]) == 2


def test_the_shipped_sweep_is_valid_and_names_existing_scenarios() -> None:
    sweep = load_sweep(ROOT / "config/sweep.yaml")
    for variant in sweep.variants:
        base = yaml.safe_load((ROOT / "specs" / f"{variant.base}.yaml").read_text())
        assert overrides(sweep, variant, base["scenarios"])
