"""Start-up cost of each stage: import time and whole-process wall time, before and after.

Each stage runs as its own process (as Snakemake runs it) on the quadrotor case, on a fresh
copy of the specs; "import" is the time to import the stage's command module in a fresh
interpreter, "wall" the whole ``python -m pinstt.commands.cli <stage> ...`` process. Medians of
``--repeat`` runs. ``--before REV`` also measures the pinstt of a git revision (extracted with
``git archive``), e.g. the commit before the start-up work::

    python benchmarks/startup.py --before 1606c40 --repeat 5 --snakemake

``--snakemake`` adds ``snakemake --cores 2 artifacts/<case>/verified.onnx`` on a fresh copy of
each tree. The machine's load average is printed with the table: timings under load are noisy.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("sample", "train", "verify", "export", "simulate")


def run(tree: Path, cwd: Path, argv: list[str]) -> float:
    """Wall seconds of one process with ``tree`` first on the path; it must succeed."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} (in {cwd}) failed:\n{done.stdout[-2000:]}"
                         f"{done.stderr[-2000:]}")
    return seconds


def import_seconds(tree: Path, stage: str) -> float:
    """Seconds to import pinstt.commands.<stage> (and all it imports) in a fresh interpreter."""
    code = ("import time; t = time.perf_counter(); import pinstt.commands.%s; "
            "print(time.perf_counter() - t)" % stage)
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip())


def tube_name(tree: Path) -> str:
    """tube.pt for a pinstt whose tube format is 1 (torch), else tube.npz."""
    code = "from pinstt.files.artifacts import FORMAT_VERSIONS as F; print(F['tube'])"
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return "tube.pt" if out.stdout.strip() == "1" else "tube.npz"


def stage_argv(stage: str, case: str, tube: str) -> list[str]:
    """The command line of one stage, writing into a/."""
    spec = f"specs/{case}.yaml"
    base = [sys.executable, "-m", "pinstt.commands.cli", stage]
    return base + {
        "sample": ["--case", spec, "-o", "a/collocation.npz"],
        "train": ["--case", spec, "--collocation", "a/collocation.npz", "-o", f"a/{tube}",
                  "--quiet"],
        "verify": ["--case", spec, "--tube", f"a/{tube}", "-o", "a/certificate.json"],
        "export": ["--case", spec, "--tube", f"a/{tube}", "--certificate", "a/certificate.json",
                   "-o", "a/verified.onnx"],
        "simulate": ["--case", spec, "--tube", "a/verified.onnx", "-o", "a/sim/nominal.mcap"],
    }[stage]


def measure_tree(tree: Path, case: str, repeat: int) -> dict[str, tuple[float, float]]:
    """(median import s, median wall s) per stage for the pinstt in ``tree``."""
    tube = tube_name(tree)
    walls: dict[str, list[float]] = {s: [] for s in STAGES}
    imports = {s: statistics.median(import_seconds(tree, s) for _ in range(repeat))
               for s in STAGES}
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="pinstt-startup-") as tmp:
            work = Path(tmp)
            shutil.copytree(tree / "specs", work / "specs")
            for stage in STAGES:  # in order: each reads what the one before wrote
                walls[stage].append(run(tree, work, stage_argv(stage, case, tube)))
    return {s: (imports[s], statistics.median(walls[s])) for s in STAGES}


def snakemake_seconds(tree: Path, case: str, repeat: int) -> float:
    """Median wall of ``snakemake --cores 2 artifacts/<case>/verified.onnx`` on fresh copies."""
    times = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="pinstt-snakemake-") as tmp:
            work = Path(tmp) / "tree"
            shutil.copytree(tree, work, ignore=shutil.ignore_patterns(
                "artifacts", ".snakemake", ".git", "__pycache__", ".venv"))
            exe = shutil.which("snakemake") or "snakemake"
            times.append(run(tree, work, [exe, "--cores", "2", f"artifacts/{case}/verified.onnx"]))
    return statistics.median(times)


def extract(rev: str, into: Path) -> Path:
    """The files of git revision ``rev`` of this repository, in ``into``."""
    into.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="quadrotor")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", metavar="REV", help="git revision to compare with")
    ap.add_argument("--snakemake", action="store_true",
                    help="also time snakemake --cores 2 artifacts/<case>/verified.onnx")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="pinstt-before-") as tmp:
        trees = {"after": ROOT}
        if args.before:
            trees = {"before": extract(args.before, Path(tmp) / "tree"), **trees}
        results = {name: measure_tree(tree, args.case, args.repeat) for name, tree in trees.items()}
        snake = ({name: snakemake_seconds(tree, args.case, args.repeat)
                  for name, tree in trees.items()} if args.snakemake else {})
    names = list(trees)
    head = f"{'stage':<9}" + "".join(f" {'import ' + n:>14} {'wall ' + n:>12}" for n in names)
    print(f"case {args.case}, median of {args.repeat}, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(head)
    print("-" * len(head))
    for stage in STAGES:
        print(f"{stage:<9}" + "".join(f" {results[n][stage][0]:>14.2f} {results[n][stage][1]:>12.2f}"
                                      for n in names))
    total = {n: sum(results[n][s][1] for s in STAGES if s != "simulate") for n in names}
    print(f"{'sum 1-4':<9}" + "".join(f" {'':>14} {total[n]:>12.2f}" for n in names))
    if snake:
        print(f"snakemake --cores 2 artifacts/{args.case}/verified.onnx: "
              + ", ".join(f"{n} {snake[n]:.2f} s" for n in names))
    return 0


if __name__ == "__main__":
    sys.exit(main())
