"""The Snakemake workflow end to end, as a new user runs it (README).

Each test copies workflow/, config/ and specs/ into a temporary folder and runs
``snakemake --cores 2`` there in a subprocess. The quadrotor chain is built once per module
(about 10 s); the other tests use their own copies.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
WORKFLOW_FILES = ("workflow", "config", "specs")
OFFLINE = ("sample", "train", "verify", "export")
#: the quadrotor states no warm start: the workflow plans first (its default warm start)
QUADROTOR = OFFLINE + ("plan",)

#: A task no tube can meet: a goal 100 m away within 1 s at L_c = 0.5 m/s.
INFEASIBLE_SPEC = """\
signal x, y
horizon 1
region Goal = ball([100, 0], 0.5)
spec F[0,1] Goal
"""
INFEASIBLE_SETTINGS = """\
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 1.0
  initial_state: [0, 0]
tube:
  L_c: 0.5
  L_r: 0.1
  grid_spacing: 0.01
training:
  max_epochs: 600
  patience: 100
"""


def fresh_copy(folder: Path) -> Path:
    """The workflow files, as a user's checkout has them, in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in WORKFLOW_FILES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, folder / name)
        else:
            shutil.copy2(src, folder / name)
    return folder


def snakemake(workdir: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """``snakemake --cores 2 ARGS`` in ``workdir``; stdout and stderr together in ``.stdout``."""
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"  # `pinstt`
    return subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", *args],
                          cwd=workdir, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=timeout, check=False)


def pinstt(workdir: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``pinstt ARGS`` in ``workdir``."""
    return subprocess.run([sys.executable, "-m", "pinstt.commands.cli", *args], cwd=workdir,
                          capture_output=True, text=True, timeout=120, check=False)


def job_counts(output: str) -> dict[str, int]:
    """The ``Job stats`` table of a snakemake run: {rule: count} (without the total)."""
    match = re.search(r"Job stats:\njob\s+count\n[- ]+\n(.*?)\ntotal\s+(\d+)", output, re.S)
    assert match, f"no job stats in:\n{output[-3000:]}"
    counts = {}
    for line in match.group(1).splitlines():
        rule, count = line.split()
        counts[rule] = int(count)
    assert sum(counts.values()) == int(match.group(2))
    return counts


def temporary_files(folder: Path) -> list[Path]:
    """Files an atomic write leaves only if it was killed mid-way."""
    return [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    """A copy in which ``artifacts/quadrotor/verified.onnx`` was built from nothing."""
    workdir = fresh_copy(tmp_path_factory.mktemp("workflow") / "checkout")
    assert not (workdir / "artifacts").exists()
    return workdir, snakemake(workdir, "artifacts/quadrotor/verified.onnx")


# ----------------------------------------------------------------------------------------
# the main job: quadrotor


def test_quadrotor_builds_from_nothing(built: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    workdir, run = built
    assert run.returncode == 0, run.stdout[-5000:]
    assert job_counts(run.stdout) == {rule: 1 for rule in QUADROTOR}
    assert "5 of 5 steps (100%) done" in run.stdout
    art = workdir / "artifacts" / "quadrotor"
    for name in ("collocation.npz", "tube.npz", "certificate.json", "verified.onnx",
                 "logs/sample.mcap", "logs/train.mcap", "logs/verify.mcap", "logs/export.mcap",
                 "logs/sample.log", "logs/train.log", "logs/verify.log", "logs/export.log"):
        assert (art / name).is_file(), name
    for rule in OFFLINE:
        assert (art / "logs" / f"{rule}.benchmark.tsv").is_file(), rule
    certificate = json.loads((art / "certificate.json").read_text())
    assert certificate["passed"] is True
    log = (art / "logs" / "verify.log").read_text()
    assert re.search(r"tube certified \(all \d+ tube checks passed\); tracking proven", log)
    assert temporary_files(workdir / "artifacts") == []


def test_rerun_is_a_no_op(built: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    workdir, first = built
    assert first.returncode == 0
    run = snakemake(workdir, "artifacts/quadrotor/verified.onnx")
    assert run.returncode == 0, run.stdout[-3000:]
    assert "Nothing to be done" in run.stdout
    assert "rule " not in run.stdout


def test_nominal_simulation_and_inspect(built: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    workdir, first = built
    assert first.returncode == 0
    run = snakemake(workdir, "artifacts/quadrotor/sim/nominal.mcap")
    assert run.returncode == 0, run.stdout[-5000:]
    assert job_counts(run.stdout) == {"simulate": 1}  # the tube chain is reused, not rebuilt
    sim = workdir / "artifacts" / "quadrotor" / "sim"
    summary = json.loads((sim / "nominal.json").read_text())
    assert (sim / "nominal.mcap").stat().st_size > 0
    assert summary["meta"]["kind"] == "simulation"

    text = pinstt(workdir, "inspect", "artifacts/quadrotor/verified.onnx", "--inputs",
                  "artifacts/quadrotor", "specs")
    assert text.returncode == 0, text.stderr
    from pinstt.files.artifacts import FORMAT_VERSIONS

    assert text.stdout.startswith(f"artifacts/quadrotor/verified.onnx: onnx "
                                  f"v{FORMAT_VERSIONS['onnx']}")
    assert "custody: consistent" in text.stdout and "NOT re-derived" in text.stdout
    checked = pinstt(workdir, "inspect", "artifacts/quadrotor/verified.onnx",
                     "--case", "specs/quadrotor.yaml")
    assert checked.returncode == 0, checked.stderr
    assert "custody: CERTIFIED for specs/quadrotor.yaml" in checked.stdout
    js = pinstt(workdir, "inspect", "--json", "artifacts/quadrotor/verified.onnx", "--inputs",
                "artifacts/quadrotor", "specs")
    rows = json.loads(js.stdout)
    kinds = {r["path"]: r["meta"]["kind"] for r in rows if "meta" in r}
    assert kinds == {"artifacts/quadrotor/verified.onnx": "onnx",
                     "artifacts/quadrotor/tube.npz": "tube",
                     "artifacts/quadrotor/certificate.json": "certificate",
                     "artifacts/quadrotor/collocation.npz": "collocation",
                     "artifacts/quadrotor/plan.npz": "plan"}
    leaves = {r["path"]: r["status"] for r in rows if "status" in r}
    assert leaves["specs/quadrotor.stl"] == "matches"
    assert leaves["specs/quadrotor.yaml"] == "matches"
    assert set(leaves.values()) == {"matches"}
    # the chain reaches the spec through every stage: onnx -> tube -> collocation -> spec
    links = {(r["path"], r["depth"]) for r in rows if "status" in r}
    assert ("artifacts/quadrotor/collocation.npz", 2) in links
    assert ("specs/quadrotor.stl", 3) in links


@pytest.mark.parametrize("edited", ["quadrotor.stl", "quadrotor.yaml"])
def test_editing_the_task_reruns_the_chain(built: tuple[Path, subprocess.CompletedProcess[str]],
                                           tmp_path: Path, edited: str) -> None:
    workdir, first = built
    assert first.returncode == 0
    copy = tmp_path / "checkout"
    shutil.copytree(workdir, copy, symlinks=True)  # keeps mtimes and .snakemake records
    unchanged = snakemake(copy, "-n", "artifacts/quadrotor/verified.onnx")
    assert "Nothing to be done" in unchanged.stdout, unchanged.stdout[-3000:]
    with open(copy / "specs" / edited, "a") as handle:
        handle.write("# edited by the user\n")
    run = snakemake(copy, "-n", "artifacts/quadrotor/verified.onnx")
    assert run.returncode == 0, run.stdout[-3000:]
    assert job_counts(run.stdout) == {rule: 1 for rule in QUADROTOR}
    assert "This was a dry-run" in run.stdout


# ----------------------------------------------------------------------------------------
# the whole workflow, and failures


def expected_all_jobs() -> dict[str, int]:
    """Jobs of the default target for the shipped config: 4 offline stages per case, a plan per
    point-mass case without a stated warm start (or with warm_start: plan), and a simulation and
    a figure folder per scenario."""
    cases = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["cases"]
    scenarios = plans = 0
    for case in cases:
        settings = yaml.safe_load((ROOT / "specs" / f"{case}.yaml").read_text())
        scenarios += len(settings.get("scenarios") or {"nominal": {}})
        warm = (settings.get("training") or {}).get("warm_start")
        plans += warm == "plan" or (warm is None and settings["system"]["model"] != "franka")
    return {**{rule: len(cases) for rule in OFFLINE}, "plan": plans, "simulate": scenarios,
            "plot": scenarios, "all": 1}


def test_dry_run_of_all_lists_every_job(tmp_path: Path) -> None:
    workdir = fresh_copy(tmp_path / "checkout")
    run = snakemake(workdir, "-n")
    assert run.returncode == 0, run.stdout[-3000:]
    assert job_counts(run.stdout) == expected_all_jobs()
    for case in yaml.safe_load((ROOT / "config" / "config.yaml").read_text())["cases"]:
        assert f"artifacts/{case}/verified.onnx" in run.stdout
    assert not (workdir / "artifacts").exists()


def test_infeasible_task_fails_with_a_message_and_no_tube(tmp_path: Path) -> None:
    """The planner proves it first (the plan is only the default warm start here, yet a proof
    stops the workflow with exit 3): train never runs, and the plan's log says why."""
    workdir = fresh_copy(tmp_path / "checkout")
    (workdir / "specs" / "far.stl").write_text(INFEASIBLE_SPEC)
    (workdir / "specs" / "far.yaml").write_text(INFEASIBLE_SETTINGS)
    run = snakemake(workdir, "artifacts/far/verified.onnx")
    assert run.returncode != 0
    assert ("pinstt plan: infeasible: specification cannot be achieved within the declared "
            "limits (proof: the reachability bound at system.velocity_limit)") in run.stdout
    assert "returned non-zero exit status 3" in run.stdout
    assert "Error in rule plan" in run.stdout and "rule train" not in run.stdout
    art = workdir / "artifacts" / "far"
    assert not (art / "plan.npz").exists()
    assert not (art / "tube.npz").exists()
    assert not (art / "verified.onnx").exists()
    assert temporary_files(workdir / "artifacts") == []
    # the logs of the failed run stay for review (Snakemake deletes outputs, not logs)
    assert "specification cannot be achieved" in (art / "logs" / "plan.log").read_text()
    from pinstt.sim.mcap_log import read_metadata, read_topics

    assert read_metadata(art / "logs" / "plan.mcap")["outcome"] == "infeasible"
    [(_, outcome)] = read_topics(art / "logs" / "plan.mcap")["/plan/outcome"]
    assert "reachability bound" in outcome["message"]
    # without the planner (a waypoint warm start), train proves it: exit 3 from train
    (workdir / "specs" / "far.yaml").write_text(
        INFEASIBLE_SETTINGS + "  warm_start: {waypoints: [{t: 0, at: [0, 0]}]}\n")
    run = snakemake(workdir, "artifacts/far/verified.onnx")
    assert ("pinstt train: infeasible: specification cannot be achieved within the declared "
            "limits (proof: the reachability bound)") in run.stdout
    assert "Error in rule train" in run.stdout and "returned non-zero exit status 3" in run.stdout
    assert read_metadata(art / "logs" / "train.mcap")["outcome"] == "infeasible"


def test_stage_errors_reach_the_snakemake_output(tmp_path: Path) -> None:
    workdir = fresh_copy(tmp_path / "checkout")
    specs = workdir / "specs"
    settings = (specs / "stlfrag-2.yaml").read_text()
    assert "spec: stlfrag-2.stl\n" in settings
    shutil.copy(specs / "stlfrag-2.stl", specs / "typo.stl")
    (specs / "typo.yaml").write_text(settings.replace("spec: stlfrag-2.stl\n", "")
                                     .replace("L_c: 0.5", "L_c: 0.5\n  Lr: 0.1"))
    (specs / "syntax.stl").write_text("signal x, y\nhorizon 20\nspec F[0,15] (x >= 1 &\n")
    (specs / "syntax.yaml").write_text(settings.replace("spec: stlfrag-2.stl", "spec: syntax.stl"))
    shutil.copy(specs / "stlfrag-2.stl", specs / "yamlbug.stl")
    (specs / "yamlbug.yaml").write_text(settings.replace("spec: stlfrag-2.stl\n", "")
                                        .replace("  L_r: 0.1", "  L_r: [0.1"))
    run = snakemake(workdir, "--keep-going", "artifacts/typo/collocation.npz",
                    "artifacts/syntax/collocation.npz", "artifacts/yamlbug/collocation.npz")
    assert run.returncode != 0
    assert "pinstt sample: invalid case settings" in run.stdout
    assert "specs/typo.yaml: key 'tube.Lr' is not a setting; did you mean 'L_r'?" in run.stdout
    assert "specs/syntax.stl:3:23: error: unexpected end of file" in run.stdout, run.stdout[-3000:]
    assert re.search(r"pinstt sample: specs/yamlbug\.yaml:\d+:\d+: not valid YAML", run.stdout)
    assert run.stdout.count("returned non-zero exit status 2") == 3
    assert "Traceback" not in run.stdout
    for case in ("typo", "syntax", "yamlbug"):
        assert not (workdir / "artifacts" / case / "collocation.npz").exists()


def test_the_spec_a_case_names_is_the_rules_input(tmp_path: Path) -> None:
    """A settings file may name another spec (``spec: shared.stl``): that file is the input."""
    workdir = fresh_copy(tmp_path / "checkout")
    specs = workdir / "specs"
    shutil.copy(specs / "stlfrag-2.stl", specs / "shared.stl")
    (specs / "variant.yaml").write_text((specs / "stlfrag-2.yaml").read_text()
                                        .replace("spec: stlfrag-2.stl", "spec: shared.stl"))
    run = snakemake(workdir, "-n", "artifacts/variant/collocation.npz")
    assert run.returncode == 0, run.stdout[-3000:]
    assert "input: specs/shared.stl, specs/variant.yaml" in run.stdout


def test_a_case_warm_started_from_the_plan_plans_first(tmp_path: Path) -> None:
    """``training.warm_start: plan``: train takes plan.npz (built by rule plan) and --plan."""
    workdir = fresh_copy(tmp_path / "checkout")
    specs = workdir / "specs"
    (specs / "planned.yaml").write_text((specs / "stlfrag-2.yaml").read_text()
                                        + "training:\n  warm_start: plan\n")
    run = snakemake(workdir, "-n", "-p", "artifacts/planned/tube.npz")
    assert run.returncode == 0, run.stdout[-3000:]
    assert job_counts(run.stdout) == {"plan": 1, "sample": 1, "train": 1}
    assert "--plan artifacts/planned/plan.npz" in run.stdout
    assert "--optional" not in run.stdout  # a stated plan must be found
    # no warm start stated: the plan is the default warm start, optional (none found: cold start)
    plain = snakemake(workdir, "-n", "-p", "artifacts/stlfrag-2/tube.npz")
    assert job_counts(plain.stdout).get("plan") == 1 and "--optional" in plain.stdout
    waypoints = snakemake(workdir, "-n", "artifacts/omnibot/tube.npz")
    assert "plan" not in job_counts(waypoints.stdout)


def test_the_test_configuration_builds_every_rule(tmp_path: Path) -> None:
    """``snakemake --directory .test``: the catalog's test layout (config and cases of its own)
    runs the whole chain, figures included, outside the repository's own config/ and specs/."""
    shutil.copytree(ROOT / "workflow", tmp_path / "workflow")
    shutil.copytree(ROOT / ".test", tmp_path / ".test",
                    ignore=shutil.ignore_patterns("artifacts", ".snakemake"))
    run = snakemake(tmp_path, "--directory", ".test")
    assert run.returncode == 0, run.stdout[-3000:]
    out = tmp_path / ".test" / "artifacts"
    (case,) = [p.name for p in out.iterdir()]
    for name in ("plan.npz", "tube.npz", "certificate.json", "verified.onnx", "sim/nominal.mcap"):
        assert (out / case / name).is_file(), name
    figures = sorted(p.name for p in (out / case / "figures" / "nominal").glob("*.png"))
    assert figures == ["nominal_signals.png", "nominal_spacetime.png", "nominal_topdown.png"]
    assert not (tmp_path / "artifacts").exists()
