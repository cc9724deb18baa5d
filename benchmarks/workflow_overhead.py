"""Snakemake's overhead on the quadrotor chain: wall time of the workflow vs. the stages' own.

From a fresh copy of workflow/, config/ and specs/ (no artifacts, no .snakemake),
runs ``snakemake --cores 2 artifacts/quadrotor/verified.onnx``, reads each stage's time from
the rules' ``benchmark:`` files (``artifacts/quadrotor/logs/<rule>.benchmark.tsv``, column
``s``: the job's wall time, Python start-up and imports included), and prints the stages, their
critical path (sample and plan side by side, then train, verify, export), the workflow's wall
time, the overhead (wall - critical path; target < 10 s) and the wall time of the no-op rerun.

Run: ``.venv/bin/python benchmarks/workflow_overhead.py [--target T] [--keep]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pinstt.baselines.ours import stage_seconds  # noqa: E402

WORKFLOW_FILES = ("workflow", "config", "specs")
#: the chain's stages in order; the first group runs side by side (--cores 2: sample and plan
#: need nothing from each other), so the critical path takes its longest member
STAGES = (("sample", "plan"), ("train",), ("verify",), ("export",))
OVERHEAD_TARGET_S = 10.0


def fresh_copy(folder: Path) -> None:
    """Copy the workflow files into ``folder`` (as a user's checkout has them)."""
    for name in WORKFLOW_FILES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, folder / name)
        else:
            shutil.copy2(src, folder / name)


def timed_snakemake(workdir: Path, target: str) -> tuple[float, str]:
    """Wall seconds of ``snakemake --cores 2 TARGET`` in ``workdir``, and its output."""
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    start = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", target], cwd=workdir,
                         env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         check=False)
    wall = time.perf_counter() - start
    if run.returncode != 0:
        sys.exit(f"snakemake failed (exit {run.returncode}):\n{run.stdout[-4000:]}")
    return wall, run.stdout


def main() -> None:
    """Build the quadrotor chain from nothing, rerun it, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", default="artifacts/quadrotor/verified.onnx")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy")
    args = parser.parse_args()
    case_dir = Path(args.target).parent
    folder = Path(tempfile.mkdtemp(prefix="pinstt-workflow-"))
    try:
        fresh_copy(folder)
        wall, _ = timed_snakemake(folder, args.target)
        noop, output = timed_snakemake(folder, args.target)
        if "Nothing to be done" not in output:
            sys.exit(f"the rerun was not a no-op:\n{output[-3000:]}")
        ran = stage_seconds(case_dir.name, folder / case_dir.parent)
        stages = {s: ran[s] for group in STAGES for s in group if s in ran}
    finally:
        if args.keep:
            print(f"(kept {folder})")
        else:
            shutil.rmtree(folder, ignore_errors=True)

    total = sum(max((stages[s] for s in group if s in stages), default=0.0) for group in STAGES)
    overhead = wall - total
    verdict = "ok" if overhead < OVERHEAD_TARGET_S else "OVER TARGET"
    rows = [(f"stage {name}", f"{secs:.2f}") for name, secs in stages.items()]
    rows += [("critical path of the stages' own times (sample | plan side by side)",
              f"{total:.2f}"),
             (f"snakemake --cores 2 {args.target} (fresh copy)", f"{wall:.2f}"),
             (f"overhead (wall - critical path; target < {OVERHEAD_TARGET_S:g} s)", f"{overhead:.2f}  {verdict}"),
             ("no-op rerun (Nothing to be done)", f"{noop:.2f}")]
    width = max(len(label) for label, _ in rows)
    print(f"{'what':<{width}}  seconds")
    print(f"{'-' * width}  -------")
    for label, value in rows:
        print(f"{label:<{width}}  {value}")


if __name__ == "__main__":
    main()
