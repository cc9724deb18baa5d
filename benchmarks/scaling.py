"""How the cost grows with the horizon and with the number of agents, through the real CLI stages.

    python benchmarks/scaling.py [--horizons 20 40 80 160 320] [--agents 1 2 4 8 16]

Two families, each with defaults only (the limits of benchmarks/new_tasks.py: |v_i| <= 1 m/s,
|a_i| <= 0.5 m/s^2 per axis, disturbance 0.02 m/s^2):

* horizon T: 1 x 1 m boxes 5 m apart along a line, one per 20 s window (about 0.3 m/s needed),
  one obstacle beside the line;
* K agents swapping across a line (T = 30 s): pairs start 3 m apart facing each other and trade
  places, every two agents at least 0.3 m apart at all times (K = 1: one agent crosses).

Each task runs `pinstt plan`, `sample`, `train --plan`, `verify` as separate processes, one thread
each (benchmarks/new_tasks.py's runner). Printed: per size the stage wall times, the plan, the
verdict (tube part certified, tracking proven) and the failing check or message.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from new_tasks import Result, Task, _settings, run_task  # noqa: E402


def horizon_task(horizon: int) -> Task:
    """Boxes 5 m apart, one per 20 s window, and an obstacle beside the line."""
    stops = horizon // 20
    regions = [f"region R{i} = corners([{5 * i + 4.5:.1f}, -0.5], [{5 * i + 5.5:.1f}, 0.5])"
               for i in range(stops)]
    regions.append("region O = corners([7, 1.5], [8, 2.5])")
    parts = [f"F[{20 * i},{20 * (i + 1)}] R{i}" for i in range(stops)]
    body = " & ".join(parts) + f" & G[0,{horizon}] !O"
    stl = f"signal x, y\nhorizon {horizon}\n\n" + "\n".join(regions) + f"\n\nspec {body}\n"
    return Task(f"horizon-{horizon}", "sequence", horizon, stl, _settings([0.0, 0.0]))


def swap_task(agents: int, horizon: int = 30) -> Task:
    """Pairs facing each other across y = 0 trade places; all agents 0.3 m apart."""
    names = [f"a{i + 1}" for i in range(agents)]
    starts, regions, goals = [], [], []
    for i, name in enumerate(names):
        column, side = i // 2, (-1.5 if i % 2 == 0 else 1.5)
        starts.append((3.0 * column, side))
        goal = (3.0 * column, -side)
        regions.append(f"region G{i + 1} = corners([{goal[0] - 0.4:.1f}, {goal[1] - 0.4:.1f}], "
                       f"[{goal[0] + 0.4:.1f}, {goal[1] + 0.4:.1f}])")
        goals.append(f"F[0,{horizon}] {name} in G{i + 1}" if agents > 1
                     else f"F[0,{horizon}] G{i + 1}")
    body = " & ".join(goals)
    if agents > 1:
        pairs = " & ".join(f"dist({a}, {b}) >= 0.3" for j, a in enumerate(names)
                           for b in names[j + 1:])
        body += f"\n   & G[0,{horizon}] ({pairs})"
    head = (f"agents {', '.join(names)} : x, y" if agents > 1 else "signal x, y")
    stl = f"{head}\nhorizon {horizon}\n\n" + "\n".join(regions) + f"\n\nspec {body}\n"
    x0 = [v for p in starts for v in p]
    return Task(f"agents-{agents}", "swap", horizon, stl, _settings(x0))


def row(label: str, r: Result) -> str:
    """One line of the table."""
    yes = lambda b: "yes" if b else "no"  # noqa: E731
    return (f"{label:<14} {r.plan:<10} {r.plan_s:>7.2f} {r.train_s:>8.2f} {r.verify_s:>8.2f} "
            f"{r.total_s:>8.2f} {r.cpu_s:>7.2f} {yes(r.certified):<5} {yes(r.tracking):<5} "
            f"{r.note}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizons", type=int, nargs="*", default=[20, 40, 80, 160, 320])
    parser.add_argument("--agents", type=int, nargs="*", default=[1, 2, 4, 8, 16])
    parser.add_argument("--keep", type=Path, help="write the tasks here and keep them")
    args = parser.parse_args()
    tasks = [horizon_task(T) for T in args.horizons] + [swap_task(k) for k in args.agents]
    print(f"{'task':<14} {'plan':<10} {'plan s':>7} {'train s':>8} {'verify s':>8} "
          f"{'total s':>8} {'cpu s':>7} {'tube':<5} {'track':<5} note", flush=True)
    with tempfile.TemporaryDirectory(prefix="pinstt-scaling-") as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for task in tasks:
            print(row(task.name, run_task(task, folder, sys.executable)), flush=True)


if __name__ == "__main__":
    main()
