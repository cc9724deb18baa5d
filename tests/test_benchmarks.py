"""Every script in benchmarks/ runs at its smallest size (a smoke run: it must not break).

The scripts that read built cases get the quadrotor (and stlcg-1) built once by the workflow
in a scratch copy of the repository. Timings are printed by the scripts, never asserted.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"

#: the smallest run of each script; {art} is the scratch build's artifacts/, {tmp} a scratch dir
SMOKE: dict[str, list[str]] = {
    "compare_methods": ["--tasks", "stlcg-1", "--artifacts", "{art}"],
    "control_speed": ["--cases", "quadrotor", "--artifacts", "{art}", "--steps", "64",
                      "--rollouts", "8", "--repeats", "1"],
    "figures": ["--cases", "quadrotor", "--tasks", "--artifacts", "{art}", "--out", "{tmp}/figures"],
    "hostile_inputs": [],
    "new_tasks": ["--tasks", "1", "--keep", "{tmp}/tasks"],
    "scaling": ["--horizons", "20", "--agents", "1", "--keep", "{tmp}/scaling"],
    "kernel_measurement": ["--range", "1"],
    "onnx_latency": ["--calls", "10", "--batch-calls", "2"],
    "paper_cases": ["--cases", "quadrotor", "--processes-only", "--artifacts", "{art}"],
    "plan_speed": ["--time-limit", "5", "quadrotor"],
    "robustness_speed": ["--sizes", "2000", "--repeats", "1", "--budget", "1"],
    "shipped_cases": ["--artifacts", "{art}", "quadrotor"],
    "slurm_overhead": [],
    "startup": ["--repeat", "1"],
    "synthesis_speed": ["--seeds", "1", "--cases", "quadrotor", "--sampled-epochs", "50"],
    "tracking": ["--cases", "quadrotor", "--rollouts", "2", "--artifacts", "{art}"],
    "verify_speed": ["--cases", "quadrotor"],
    "workflow_overhead": [],
}
#: scripts that need something this machine may lack, and how to tell
NEEDS = {"slurm_overhead": ("sbatch", "a SLURM cluster (tests/cluster/run_slurm.sh)")}
#: the targets the scratch build makes
TARGETS = ["artifacts/quadrotor/verified.onnx", "artifacts/quadrotor/sim/nominal.mcap",
           "artifacts/quadrotor/controller/controller.c", "artifacts/stlcg-1/verified.onnx"]


def test_every_benchmark_has_a_smoke_run() -> None:
    assert sorted(p.stem for p in BENCHMARKS.glob("*.py")) == sorted(SMOKE)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:  # noqa: ANN001
    """A scratch copy of the workflow with the quadrotor and stlcg-1 built."""
    root = tmp_path_factory.mktemp("bench")
    for name in ("workflow", "config", "specs"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, root / name)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-m", "snakemake", "--cores", "1", *TARGETS],
                   cwd=root, env=env, check=True, capture_output=True, text=True)
    return root


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SMOKE))
def test_benchmark_smoke_run(name: str, built: Path, tmp_path: Path) -> None:
    if name in NEEDS and shutil.which(NEEDS[name][0]) is None:
        pytest.skip(f"{name} needs {NEEDS[name][1]}")
    args = [a.format(art=built / "artifacts", tmp=tmp_path) for a in SMOKE[name]]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, str(BENCHMARKS / f"{name}.py"), *args], cwd=built,
                          env=env, capture_output=True, text=True, timeout=1800)
    if done.returncode == 77:  # the script's own "cannot run here" (e.g. no SLURM cluster)
        pytest.skip(f"{name}: {(done.stdout + done.stderr).strip().splitlines()[-1][:300]}")
    assert done.returncode == 0, f"{name}: exit {done.returncode}\n{done.stderr[-3000:]}"
    assert done.stdout.strip(), f"{name}: printed nothing"
