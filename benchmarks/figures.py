"""The paper's figures from this repository's runs, written small under docs/figures/.

    python benchmarks/figures.py --results results.npz [--cases quadrotor omnibot formation franka]

``--results``: the ``--save`` file of benchmarks/compare_methods.py (every method's nominal
trajectory on the four benchmark tasks, one figure per task). ``--cases``: each case study's
nominal run through ``pinstt simulate`` (its certified tube), then the space-time, top-down
and signal figures of :func:`pinstt.sim.plot.plot_run`.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pinstt.sim.plot import plot_methods, plot_run  # noqa: E402
from pinstt.sim.regions import region_primitives  # noqa: E402
from pinstt.stl.parser import parse_file  # noqa: E402
from pinstt.stl.roles import region_roles  # noqa: E402

OUT = ROOT / "docs" / "figures"
SHOWN = ("PINSTT (ours)", "MILP + PD", "MPC", "CBF-QP", "PPC", "STT (SMT, z3)",
         "Gradient (stlcg) + PD")


def method_figures(results: Path, out: Path = OUT) -> list[Path]:
    """One figure per benchmark task with every method's nominal trajectory."""
    data = np.load(results)
    runs: dict[str, list[tuple[str, np.ndarray]]] = {}
    for key in sorted(k for k in data.files if k.startswith("k")):
        method, task, scenario = str(data[key]).split("|")
        if scenario == "nominal" and method in SHOWN:
            runs.setdefault(task, []).append((method, data["x" + key[1:]]))
    paths = []
    for task, items in runs.items():
        spec = parse_file(ROOT / "specs" / f"{task}.stl")
        items.sort(key=lambda r: SHOWN.index(r[0]))
        regions = region_primitives(dict(spec.regions), region_roles(spec))
        paths.append(plot_methods(items, regions,
                                  out / f"compare_{task}.png", f"{task}: every method, nominal",
                                  spec.layout.components))
    return paths


def case_figures(case: str, out: Path = OUT, artifacts: Path = ROOT / "artifacts") -> list[Path]:
    """Simulate the case's nominal scenario and draw its three figures."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / f"{case}.mcap"
        subprocess.run(["pinstt", "simulate", "--case", f"specs/{case}.yaml", "--tube",
                        str(artifacts / case / "verified.onnx"), "-o", str(log), "--rollouts", "1"],
                       cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        return plot_run(log, out)


def shrink(path: Path) -> None:
    """Re-save a figure with a 256-colour palette (a third of the size, same look) for the repo."""
    from PIL import Image

    with Image.open(path) as im:
        small = im.convert("RGB").quantize(colors=256)
    small.save(path, optimize=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path)
    parser.add_argument("--cases", nargs="*", default=[])
    parser.add_argument("--out", type=Path, default=OUT, help="folder of the figures")
    parser.add_argument("--artifacts", type=Path, default=ROOT / "artifacts",
                        help="where the cases' verified.onnx are")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    paths = method_figures(args.results, args.out) if args.results else []
    for case in args.cases:
        paths += case_figures(case, args.out, args.artifacts.resolve())
    for p in paths:
        shrink(p)
        print(f"{p}  {p.stat().st_size // 1024} kB")


if __name__ == "__main__":
    main()
