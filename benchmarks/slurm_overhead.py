"""Through SLURM vs. locally: wall time, the stages' own times, overhead per job, same artifacts.

Builds the quadrotor pipeline (``artifacts/quadrotor/verified.onnx`` and
``artifacts/quadrotor/sim/nominal.mcap``) and, with ``--sweep``, a sweep, twice each from a fresh
copy of the workflow: through a real single-node SLURM cluster on this machine
(``tests/cluster/run_slurm.sh``: ``snakemake --profile profiles/slurm``, one sbatch job per
case or variant, see the profile) and locally (``snakemake --cores 2``). For each it prints the
wall time, the jobs, the sum of the stages' own times (column ``s`` of every
``artifacts/**/logs/*.benchmark.tsv``: the stage's command, its Python start-up included) and
their CPU time, the machine's load average before and after, and the overhead per stage job:

* a chain (the pipeline: each stage waits for the one before): (wall - sum) / jobs;
* a parallel build (the sweep, on C CPUs: 2 locally, the node's CPUs through SLURM):
  (C x wall - sum) / jobs, i.e. every CPU-second not spent in a stage, idle ones included.

Then it compares what the two builds made, per case: the certificate without its provenance
(``meta``) and without ``tube_sha256`` (tube.npz records its creation time), the network weights
in tube.npz (its ``w/*`` arrays and architecture), and verified.onnx as a file and without its
metadata (the graph that computes the tube; the metadata holds provenance times and the hashes
of the files that carry them).

Needs root (the cluster's daemons) and slurm-wlm + munge or apt to install them; elsewhere it
says why and exits 77 without building anything. The machine should be quiet: other work slows
the stages, which the sum absorbs, but also Snakemake's own start-ups, which it does not.

Run: ``.venv/bin/python benchmarks/slurm_overhead.py [--sweep [config/sweep.yaml]]
[--slurm-args '--group-components chain=4']``.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tests" / "cluster" / "run_slurm.sh"
WORKFLOW_FILES = ("workflow", "config", "specs", "profiles")
PIPELINE = ("artifacts/quadrotor/verified.onnx", "artifacts/quadrotor/sim/nominal.mcap")
LOCAL_CORES = 2
TARGET_S = 2.0
SKIPPED = 77


@dataclass
class Run:
    """One build: where its artifacts are, how long it took, at which load, with how many jobs."""

    artifacts: Path
    wall: float
    load: tuple[float, float]
    cpus: int
    sbatch_jobs: int | None = None

    def stages(self) -> list[tuple[float, float]]:
        """(wall s, cpu s) of every stage job, from its benchmark file."""
        out = []
        for tsv in sorted(self.artifacts.rglob("logs/*.benchmark.tsv")):
            with open(tsv, newline="") as handle:
                row = list(csv.DictReader(handle, delimiter="\t"))[-1]
            out.append((float(row["s"]), float(row["cpu_time"])))
        return out


def fresh_copy(folder: Path) -> None:
    """The workflow files, as a user's checkout has them (no artifacts, no .snakemake)."""
    for name in WORKFLOW_FILES:
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy2)(src, folder / name)


def load1() -> float:
    return os.getloadavg()[0]


def local_build(targets: list[str], config_args: list[str]) -> Run:
    """``snakemake --cores 2 TARGETS`` in a fresh copy."""
    folder = Path(tempfile.mkdtemp(prefix="pinstt-local-"))
    fresh_copy(folder)
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["PYTHONPATH"] = f"{ROOT}{os.pathsep}{env['PYTHONPATH']}" if env.get("PYTHONPATH") else str(ROOT)
    before = load1()
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", str(LOCAL_CORES),
                           *targets, *config_args], cwd=folder, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, check=False)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"local snakemake failed (exit {proc.returncode}):\n{proc.stdout[-4000:]}")
    return Run(folder / "artifacts", wall, (before, load1()), LOCAL_CORES)


def slurm_build(targets: list[str], config_args: list[str], slurm_args: str, timeout: int,
                keep: Path) -> Run:
    """The same through tests/cluster/run_slurm.sh; exits 77 with its reason where it cannot run."""
    env = dict(os.environ)
    env.update(PINSTT_SLURM_KEEP=str(keep), PINSTT_SLURM_TIMEOUT=str(timeout),
               PINSTT_SLURM_SNAKEMAKE_ARGS=" ".join([*config_args, slurm_args]).strip())
    before = load1()
    proc = subprocess.run(["bash", str(SCRIPT), *targets], cwd=ROOT, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, check=False,
                          timeout=timeout + 300)
    after = load1()
    if proc.returncode == SKIPPED:
        reason = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "skipped"
        print(f"no SLURM cluster on this machine ({reason}): this benchmark starts one with "
              f"{SCRIPT.relative_to(ROOT)}, which needs root and slurm-wlm + munge (or apt to "
              "install them) and snakemake-executor-plugin-slurm (pip install -e '.[cluster]').")
        sys.exit(SKIPPED)
    if proc.returncode != 0:
        sys.exit(f"the SLURM run failed (exit {proc.returncode}):\n{proc.stderr[-5000:]}")
    found = re.search(r"(\d+) jobs via SLURM; wall ([0-9.]+) s", proc.stderr)
    if not found:
        sys.exit(f"run_slurm.sh printed no wall time:\n{proc.stderr[-3000:]}")
    cpus = re.search(r"cluster up: \S+ \d+ \S+ (\d+) CPUs", proc.stderr)
    return Run(keep, float(found.group(2)), (before, after),
               int(cpus.group(1)) if cpus else os.cpu_count() or 1, int(found.group(1)))


def canonical(obj: object) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()


def certificate_hashes(path: Path) -> tuple[str, str]:
    """sha256 of the certificate less ``meta``, and less ``meta`` and ``tube_sha256``."""
    cert = json.loads(path.read_text())
    cert.pop("meta", None)
    first = canonical(cert)
    cert.pop("tube_sha256", None)
    return first, canonical(cert)


def weights_hash(path: Path) -> str:
    """sha256 of tube.npz's network: its architecture and every ``w/*`` array."""
    digest = hashlib.sha256()
    with np.load(path, allow_pickle=False) as z:
        for key in sorted(k for k in z.files if k == "architecture" or k.startswith("w/")):
            digest.update(key.encode())
            digest.update(np.ascontiguousarray(z[key]).tobytes())
    return digest.hexdigest()


def onnx_hashes(path: Path) -> tuple[str, str | None]:
    """sha256 of verified.onnx, and of its model without metadata (None without onnx)."""
    whole = hashlib.sha256(path.read_bytes()).hexdigest()
    try:
        import onnx

        from pinstt.certify.custody import graph_bytes
    except ImportError:
        return whole, None
    return whole, hashlib.sha256(graph_bytes(onnx.load(str(path)))).hexdigest()


def compare(local: Path, slurm: Path) -> list[tuple[str, int, int]]:
    """(what, how many match, of how many) over every case both builds certified."""
    checks: dict[str, list[bool]] = {}

    def add(what: str, same: bool) -> None:
        checks.setdefault(what, []).append(same)

    for cert in sorted(local.rglob("certificate.json")):
        case = cert.parent.relative_to(local)
        other = slurm / case
        if not (other / "certificate.json").exists():
            add("certificate present", False)
            continue
        a, b = certificate_hashes(cert), certificate_hashes(other / "certificate.json")
        add("certificate less meta", a[0] == b[0])
        add("certificate less meta and tube_sha256", a[1] == b[1])
        add("tube.npz weights", weights_hash(cert.parent / "tube.npz") == weights_hash(other / "tube.npz"))
        if (cert.parent / "verified.onnx").exists():
            x, y = onnx_hashes(cert.parent / "verified.onnx"), onnx_hashes(other / "verified.onnx")
            add("verified.onnx file", x[0] == y[0])
            if x[1] is not None:
                add("verified.onnx less metadata (graph)", x[1] == y[1])
    return [(what, sum(same), len(same)) for what, same in checks.items()]


def row(name: str, how: str, run: Run, parallel: bool) -> list[str]:
    stages = run.stages()
    total = sum(s for s, _ in stages)
    cpu = sum(c for _, c in stages)
    capacity = run.cpus * run.wall if parallel else run.wall
    per_job = (capacity - total) / len(stages) if stages else float("nan")
    jobs = f"{len(stages)}" + (f" in {run.sbatch_jobs} sbatch" if run.sbatch_jobs is not None else "")
    verdict = "ok" if per_job <= TARGET_S else "over"
    return [name, how, jobs, f"{run.wall:.1f}", f"{total:.1f}", f"{cpu:.1f}",
            f"{per_job:.2f} {verdict}", f"{run.load[0]:.1f} -> {run.load[1]:.1f}"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", nargs="?", const="config/sweep.yaml", default=None,
                        help="also a sweep (default file config/sweep.yaml; others must lie "
                             "under config/, which is copied)")
    parser.add_argument("--slurm-args", default="",
                        help="more snakemake arguments for the SLURM runs")
    parser.add_argument("--timeout", type=int, default=1200, help="s per SLURM run")
    parser.add_argument("--keep", action="store_true", help="keep the builds' folders")
    args = parser.parse_args()

    builds = [("quadrotor pipeline", list(PIPELINE), [], False)]
    if args.sweep:
        config = [] if args.sweep == "config/sweep.yaml" else ["--config", f"sweep={args.sweep}"]
        builds.append((f"sweep {args.sweep}", ["sweep"], config, True))

    rows, comparisons, folders = [], [], []
    try:
        for name, targets, config, parallel in builds:
            keep = Path(tempfile.mkdtemp(prefix="pinstt-slurm-keep-"))
            folders.append(keep)
            slurm = slurm_build(targets, config, args.slurm_args, args.timeout, keep)
            local = local_build(targets, config)
            folders.append(local.artifacts.parent)
            rows.append(row(name, f"--profile profiles/slurm {args.slurm_args}".strip(), slurm, parallel))
            rows.append(row(name, f"--cores {LOCAL_CORES}", local, parallel))
            comparisons.append((name, compare(local.artifacts, slurm.artifacts)))
    finally:
        if args.keep:
            print(f"(kept {' '.join(map(str, folders))})")
        else:
            for folder in folders:
                shutil.rmtree(folder, ignore_errors=True)

    head = ["build", "run", "stage jobs", "wall s", "sum of stages s", "stages' CPU s",
            f"overhead/job s (target {TARGET_S:g})", "load avg (1 min) before -> after"]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    for r in [head, ["-" * w for w in widths], *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip())
    print("overhead/job: a chain (wall - sum) / jobs; a sweep (CPUs x wall - sum) / jobs, "
          f"CPUs {LOCAL_CORES} locally, the node's through SLURM; {os.cpu_count()} CPUs here")
    for name, checks in comparisons:
        print(f"{name}, SLURM vs local: " + "; ".join(f"{what} {same}/{of}" for what, same, of in checks))


if __name__ == "__main__":
    main()
