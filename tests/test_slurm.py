"""The workflow on a real single-node SLURM cluster (tests/cluster/run_slurm.sh), when it can run.

The script installs slurm-wlm and munge with apt when missing, starts munged, slurmctld and
slurmd on localhost, runs the quadrotor pipeline with `snakemake --profile profiles/slurm` and
stops them again; it exits 77 when it cannot run here (not root, no apt, no plugin), which
skips this test with the script's reason. Run with `pytest -m slurm` (.ci/run does).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slurm, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tests" / "cluster" / "run_slurm.sh"


def run_script(**env: str) -> subprocess.CompletedProcess[str]:
    """tests/cluster/run_slurm.sh with these environment variables; skips where it cannot run."""
    env = {**os.environ, "PINSTT_SLURM_TIMEOUT": os.environ.get("PINSTT_SLURM_TIMEOUT", "420"),
           **env}
    proc = subprocess.run(["bash", str(SCRIPT)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900)
    if proc.returncode == 77:
        pytest.skip(proc.stderr.strip().splitlines()[-1])
    return proc


def test_quadrotor_pipeline_through_slurm() -> None:
    proc = run_script()
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    assert "passed, tracking proven: True" in proc.stdout
    assert "[run_slurm] passed" in proc.stderr
    # the profile's job group: the whole chain (sample ... simulate) is one sbatch job
    assert "[run_slurm] 1 jobs via SLURM" in proc.stderr, proc.stderr[-3000:]


def test_a_refused_train_args_stops_the_run_before_any_job() -> None:
    # train_args is allow-listed (pinstt.pipeline.workflow_args): an unknown option is refused
    # while the workflow is read, with the config key named, and nothing reaches the cluster
    proc = run_script(PINSTT_SLURM_SNAKEMAKE_ARGS="--config train_args=--no-such-option")
    assert proc.returncode != 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    assert "train_args: '--no-such-option' is not allowed" in proc.stderr, proc.stderr[-5000:]
    assert "[run_slurm] 1 jobs via SLURM" not in proc.stderr, proc.stderr[-3000:]
