"""The docs' figures (docs/figures/*.png), redrawn from tubes built at this commit, with a
manifest (docs/figures/manifest.json) of what each was drawn from and the numbers it shows.

    python benchmarks/figures.py                          # build the cases from nothing, draw all
    python benchmarks/figures.py --artifacts artifacts    # draw from cases built already
    python benchmarks/figures.py --check [--artifacts D]  # recompute the numbers, compare

Case figures: each case study's nominal run (``pinstt simulate --rollouts 1``) through its
certified tube, drawn by :func:`pinstt.sim.plot.plot_run` (space-time, top-down, signals).
Comparison figures: every method's nominal trajectory on the four benchmark tasks, from
``benchmarks/compare_methods.py --save`` (needs the ``baselines`` extra).

Without ``--artifacts`` the cases are first built from nothing by the workflow in a scratch
copy of workflow/, config/ and specs/ (``--workdir``; a temporary folder by default), so every
figure comes from this commit's code. The manifest records per figure the case, the sha256 of
the PNG and of the artifacts it was drawn from, the commit, and the numbers the figure shows.
``--check`` recomputes those numbers from the artifacts and exits 1 when one differs by more
than the manifest's tolerance (training is deterministic on one machine, not bit for bit
across CPUs) or a PNG is not the one the manifest names. Drawing a subset (``--cases``,
``--tasks``) keeps the other figures' entries.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pinstt import __version__  # noqa: E402
from pinstt.files.artifacts import write_json  # noqa: E402

OUT = ROOT / "docs" / "figures"
MANIFEST = "manifest.json"
#: the case studies drawn as space-time, top-down and signal figures
CASES = ("quadrotor", "omnibot", "formation", "franka")
#: the benchmark tasks drawn as one figure of every method each
TASKS = ("stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2")
#: how far a recomputed number may be from the recorded one: |a - b| <= absolute + relative *
#: max(|a|, |b|); the figures' numbers are printed to 2-3 digits
TOLERANCE = {"relative": 0.05, "absolute": 0.002}
PINSTT = "PINSTT (ours)"
SHOWN = (PINSTT, "MILP + PD", "MPC", "CBF-QP", "PPC", "STT (SMT, z3)", "Gradient (stlcg) + PD")
#: the artifacts of a case that a figure is drawn from, hashed into the manifest
TUBE_FILES = ("verified.onnx", "certificate.json", "tube.npz")
#: the packages the comparison figures' baselines need (the baselines extra)
BASELINE_MODULES = ("highspy", "scipy", "osqp", "z3")


def sha256(path: Path) -> str:
    """The file's sha256, hex."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def source_commit() -> str:
    """HEAD's short hash, with ``+changes`` when the code or cases differ from it."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                              check=False).stdout.strip()

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    changed = git("status", "--porcelain", "--", "pinstt", "workflow", "config", "specs",
                  "benchmarks")
    return head + ("+changes" if changed else "")


def build(workdir: Path, cases: list[str], cores: int) -> Path:
    """Build each case's verified.onnx from nothing in a copy of the workflow; its artifacts/."""
    if (workdir / "artifacts").exists():
        sys.exit(f"{workdir}/artifacts exists: the scratch build starts from nothing (remove "
                 "it, or pass --artifacts to draw from it)")
    for name in ("workflow", "config", "specs"):
        if not (workdir / name).exists():
            shutil.copytree(ROOT / name, workdir / name)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    targets = [f"artifacts/{case}/verified.onnx" for case in cases]
    print(f"building {len(cases)} cases in {workdir} (snakemake --cores {cores})", flush=True)
    log = workdir / "build.log"
    with log.open("w") as out:
        run = subprocess.run([sys.executable, "-m", "snakemake", "--cores", str(cores),
                              "--keep-going", *targets], cwd=workdir, env=env, stdout=out,
                             stderr=subprocess.STDOUT, check=False)
    if run.returncode:
        sys.exit(f"the build failed (exit {run.returncode}); its output: {log}\n"
                 + log.read_text()[-3000:])
    return workdir / "artifacts"


def tube_inputs(case: str, specs: Path, artifacts: Path) -> dict[str, str]:
    """sha256 of the case's settings and of the tube artifacts a figure is drawn from."""
    files = {f"specs/{case}.yaml": specs / f"{case}.yaml"}
    files.update({f"artifacts/{case}/{name}": artifacts / case / name for name in TUBE_FILES})
    return {name: sha256(path) for name, path in files.items() if path.is_file()}


def case_run(case: str, specs: Path, artifacts: Path, folder: Path) -> tuple[Path, dict[str, float]]:
    """Simulate the case's nominal scenario (one rollout); the log and the numbers it shows."""
    from pinstt.sim.plot import RunLog, shown_numbers

    log = folder / f"{case}.mcap"
    run = subprocess.run([sys.executable, "-m", "pinstt.commands.cli", "simulate", "--case",
                          str(specs / f"{case}.yaml"), "--tube",
                          str(artifacts / case / "verified.onnx"), "-o", str(log),
                          "--rollouts", "1", "--quiet"], cwd=specs.parent, capture_output=True,
                         text=True, check=False)
    if run.returncode:
        sys.exit(f"{case}: pinstt simulate failed (exit {run.returncode}):\n{run.stderr[-3000:]}")
    numbers = shown_numbers(RunLog(log))
    stl = json.loads(log.with_suffix(".json").read_text())["summary"].get("stl") or {}
    if "min_robustness" in stl:
        numbers["robustness"] = float(stl["min_robustness"])
    return log, numbers


def pinstt_numbers(task: str, specs: Path, artifacts: Path) -> dict[str, float]:
    """PINSTT's nominal run on a benchmark task, as compare_methods.py runs it: its robustness
    and max |u_i|, the numbers its line in the comparison figure stands for."""
    from pinstt.baselines import ours

    result, _ = ours.simulate(task, "nominal", specs, artifacts)
    return {"robustness": float(result.robustness), "max_input": float(result.max_input)}


def shrink(path: Path) -> None:
    """Re-save a figure with a 256-colour palette (a third of the size, same look) for the repo."""
    from PIL import Image

    with Image.open(path) as im:
        small = im.convert("RGB").quantize(colors=256)
    small.save(path, optimize=True)


def entry(path: Path, stamp: dict[str, str], **fields: Any) -> dict[str, Any]:
    """The manifest entry of a figure just drawn (shrunk first: the hash is the shipped PNG's)."""
    shrink(path)
    return {**fields, "sha256": sha256(path), **stamp}


def case_figures(case: str, out: Path, specs: Path, artifacts: Path,
                 stamp: dict[str, str]) -> dict[str, dict[str, Any]]:
    """Draw the case's three figures from its nominal run; their manifest entries."""
    from pinstt.sim.plot import plot_run

    print(f"{case}: simulating the nominal run and drawing its figures", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        log, numbers = case_run(case, specs, artifacts, Path(tmp))
        paths = plot_run(log, out)
    inputs = tube_inputs(case, specs, artifacts)
    return {p.name: entry(p, stamp, kind="case", case=case, scenario="nominal",
                          inputs=inputs, numbers=numbers) for p in paths}


def compare_figures(tasks: list[str], out: Path, specs: Path, artifacts: Path,
                    stamp: dict[str, str]) -> dict[str, dict[str, Any]]:
    """Run compare_methods.py on the tasks and draw one figure per task; their entries."""
    from pinstt.sim.plot import plot_methods
    from pinstt.sim.regions import region_primitives
    from pinstt.stl.parser import parse_file
    from pinstt.stl.roles import region_roles

    with tempfile.TemporaryDirectory() as tmp:
        results = Path(tmp) / "results.npz"
        print(f"benchmarks/compare_methods.py --tasks {' '.join(tasks)} (a few minutes)",
              flush=True)
        run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "compare_methods.py"),
                              "--tasks", *tasks, "--artifacts", str(artifacts), "--save",
                              str(results)], capture_output=True, text=True, check=False)
        if run.returncode:
            sys.exit(f"compare_methods.py failed (exit {run.returncode}):\n"
                     f"{(run.stdout + run.stderr)[-3000:]}")
        data = dict(np.load(results))
    runs: dict[str, list[tuple[str, np.ndarray, np.ndarray]]] = {}
    for key in sorted(k for k in data if k.startswith("k")):
        method, task, scenario = str(data[key]).split("|")
        if scenario == "nominal" and method in SHOWN:
            runs.setdefault(task, []).append((method, data["x" + key[1:]], data["s" + key[1:]]))
    entries = {}
    for task in tasks:
        items = sorted(runs.get(task, []), key=lambda r: SHOWN.index(r[0]))
        if not items or items[0][0] != PINSTT:
            sys.exit(f"{task}: compare_methods.py returned no PINSTT run to draw")
        spec = parse_file(specs / f"{task}.stl")
        regions = region_primitives(dict(spec.regions), region_roles(spec))
        path = plot_methods([(m, x) for m, x, _ in items], regions, out / f"compare_{task}.png",
                            f"{task}: every method, nominal", spec.layout.components)
        # s: offline s, online s, online s per step, robustness, satisfied, max |u_i|
        outcome = {m: {"robustness": float(s[3]), "max_input": float(s[5])} for m, _, s in items}
        entries[path.name] = entry(path, stamp, kind="comparison", case=task,
                                   scenario="nominal", methods=[m for m, _, _ in items],
                                   inputs=tube_inputs(task, specs, artifacts),
                                   numbers=outcome.pop(PINSTT), baselines=outcome)
    return entries


def differences(recorded: dict[str, float], measured: dict[str, float],
                tolerance: dict[str, float]) -> list[str]:
    """The recorded numbers that a measurement does not match within the tolerance."""
    out = []
    for name in sorted(set(recorded) | set(measured)):
        a, b = recorded.get(name), measured.get(name)
        if a is None or b is None:
            out.append(f"{name}: recorded {a}, now {b}")
        elif abs(a - b) > tolerance["absolute"] + tolerance["relative"] * max(abs(a), abs(b)):
            out.append(f"{name}: recorded {a:.4g}, now {b:.4g}")
    return out


def check(out: Path, specs: Path, artifacts: Path) -> list[str]:
    """Every figure of the manifest against its PNG and against numbers recomputed from
    ``artifacts``: the problems found (none: the figures match these tubes)."""
    path = out / MANIFEST
    if not path.is_file():
        return [f"{path}: no manifest (python benchmarks/figures.py writes it)"]
    manifest = json.loads(path.read_text())
    figures, tolerance = manifest["figures"], manifest["tolerance"]
    problems = [f"{p.name}: not in {path}" for p in sorted(out.glob("*.png"))
                if p.name not in figures]
    measured: dict[tuple[str, str], dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, fig in sorted(figures.items()):
            png = out / name
            if not png.is_file():
                problems.append(f"{name}: in the manifest, but no such file")
                continue
            if sha256(png) != fig["sha256"]:
                problems.append(f"{name}: the PNG is not the one the manifest was written with")
            key = (fig["kind"], fig["case"])
            if key not in measured:
                if not (artifacts / fig["case"] / "verified.onnx").is_file():
                    problems.append(f"{name}: {artifacts}/{fig['case']}/verified.onnx not built")
                    measured[key] = {}
                    continue
                measured[key] = (case_run(fig["case"], specs, artifacts, Path(tmp))[1]
                                 if fig["kind"] == "case" else
                                 pinstt_numbers(fig["case"], specs, artifacts))
            if measured[key]:
                problems += [f"{name}: {d}" for d in
                             differences(fig["numbers"], measured[key], tolerance)]
            print(f"checked {name}", flush=True)
    return problems


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", default=list(CASES),
                        help=f"case studies to draw (default: {' '.join(CASES)})")
    parser.add_argument("--tasks", nargs="*", default=list(TASKS),
                        help=f"benchmark tasks of the comparison figures (default: {' '.join(TASKS)})")
    parser.add_argument("--out", type=Path, default=OUT, help="folder of the figures and manifest")
    parser.add_argument("--artifacts", type=Path,
                        help="draw from the cases built here (default: build them from nothing)")
    parser.add_argument("--specs", type=Path, help="the cases' settings (default: specs/ beside "
                        "--artifacts, else this checkout's)")
    parser.add_argument("--workdir", type=Path, help="where the scratch build runs (default: a "
                        "temporary folder, removed after)")
    parser.add_argument("--cores", type=int, default=2, help="snakemake --cores of the build")
    parser.add_argument("--check", action="store_true",
                        help="compare the figures and manifest with the tubes instead of drawing")
    args = parser.parse_args()
    needed = ("matplotlib", *(BASELINE_MODULES if args.tasks and not args.check else ()))
    missing = [m for m in needed if importlib.util.find_spec(m) is None]
    if missing:
        sys.exit(f"needs {', '.join(missing)}: pip install -e '.[plot,baselines]' (the "
                 "comparison figures' baselines; --tasks with no task skips them)")
    with tempfile.TemporaryDirectory() as tmp:
        artifacts = args.artifacts
        if artifacts is None:
            workdir = args.workdir or Path(tmp)
            workdir.mkdir(parents=True, exist_ok=True)
            if args.check:  # the cases the manifest names
                figures = json.loads((args.out / MANIFEST).read_text())["figures"]
                names = sorted({f["case"] for f in figures.values()})
            else:
                names = list(dict.fromkeys(args.cases + args.tasks))
            artifacts = build(workdir.resolve(), names, args.cores)
        artifacts = artifacts.resolve()
        specs = (args.specs or (artifacts.parent / "specs" if (artifacts.parent / "specs").is_dir()
                                else ROOT / "specs")).resolve()
        if args.check:
            problems = check(args.out, specs, artifacts)
            for p in problems:
                print(f"MISMATCH {p}")
            print(f"{args.out / MANIFEST}: " + (f"{len(problems)} problem(s)" if problems else
                  "every figure matches the tubes in " + str(artifacts)))
            sys.exit(1 if problems else 0)
        draw(args, specs, artifacts)


def draw(args: argparse.Namespace, specs: Path, artifacts: Path) -> None:
    """Draw the chosen figures and write the manifest (other figures' entries kept)."""
    args.out.mkdir(parents=True, exist_ok=True)
    stamp = {"commit": source_commit(), "pinstt": __version__,
             "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"),
             "machine": f"{os.cpu_count()}-core {platform.machine()} CPU"}
    figures: dict[str, dict[str, Any]] = {}
    for case in args.cases:
        figures.update(case_figures(case, args.out, specs, artifacts, stamp))
    if args.tasks:
        figures.update(compare_figures(args.tasks, args.out, specs, artifacts, stamp))
    path = args.out / MANIFEST
    old = json.loads(path.read_text())["figures"] if path.is_file() else {}
    kept = {k: v for k, v in old.items() if k not in figures and (args.out / k).is_file()}
    write_json(path, {"command": "python benchmarks/figures.py", "tolerance": TOLERANCE,
                      "figures": dict(sorted({**kept, **figures}.items()))})
    for name in sorted(figures):
        print(f"{args.out / name}  {(args.out / name).stat().st_size // 1024} kB")
    print(f"{path}: {len(figures)} figure(s) drawn, {len(kept)} kept")


if __name__ == "__main__":
    main()
