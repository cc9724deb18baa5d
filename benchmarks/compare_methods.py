"""The paper's Sec. 6 comparison, re-measured: every method on stlcg-1/2 and stlfrag-1/2.

    python benchmarks/compare_methods.py [--tasks stlcg-1 ...] [--save results.npz]

Needs the four tubes (``snakemake --cores 1 artifacts/<task>/verified.onnx``) and the
``baselines`` extra (``pip install -e '.[baselines]'``). Prints three tables: computation time
(offline + online, as the paper splits them), the maximum input per scenario, and the
robustness / satisfaction of every closed loop (pinstt's semantics on the run at 0.01 s). The
paper's figures (RTX 3080 Ti desktop; baselines from their authors' setups) stand beside ours.
All solvers run single-threaded on this machine's CPU. Every method is timed the same way: its
own work in this process, imports excluded; PINSTT's offline stages (sample, plan, train,
verify) are run here for that, and their tube is checked to be the workflow's own. The
workflow's separate CLI processes, start-ups included, are printed beside.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the built cases (``--artifacts``)
ARTIFACTS = ROOT / "artifacts"
sys.path.insert(0, str(ROOT))

from pinstt.baselines import cbf, gradient, milp, mpc, ours, ppc, stt  # noqa: E402
from pinstt.baselines.common import SCENARIOS, BaselineResult, load_task  # noqa: E402
from pinstt.errors import PinsttError  # noqa: E402

TASKS = ["stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2"]
#: Paper Table (computation time, s, offline + online) and max input on stlcg-1.
PAPER_TIME = {"PINSTT (ours)": [8.068, 3.716, 3.785, 2.409],
              "STT (SMT, z3)": [28.504, 0.414, 7.589, 0.156],
              "MILP + PD": [51.533, 1.941, 157.959, 2.060],
              "MPC": [44.532, 1.936, 159.288, 2.424]}
PAPER_UMAX = {"PINSTT (ours)": ("0.75", "0.75"), "STT (SMT, z3)": ("1.27", "7.19"),
              "CBF-QP (no input bound)": ("1.45", "–"), "MILP + PD": ("3.2", "–")}
OURS_SCENARIOS = {"nominal": "nominal", "mass+30%": {"disturbance": "none", "mass_ratio": 1.3},
                  "disturbed": SCENARIOS["disturbed"]}


def run_task(name: str, log: list[str]) -> list[BaselineResult]:
    """Every method on one task, all three scenarios each."""
    task = load_task(name, ROOT / "specs")
    out: list[BaselineResult] = []
    say = lambda s: (print(f"  {name}: {s}", file=sys.stderr, flush=True))  # noqa: E731
    try:
        synth = ours.synthesise(name, ROOT / "specs", ARTIFACTS)
    except PinsttError as exc:
        sys.exit(f"{name}: PINSTT's stages failed in process, so its time cannot be measured: "
                 f"{str(exc).splitlines()[0]}")
    problems = [text for text, bad in (
        ("not certified", not synth["certified"]),
        (f"not the workflow's (rebuild artifacts/{name} with this version)", not synth["same_tube"]))
        if bad]
    if problems:
        sys.exit(f"{name}: the in-process tube is {' and '.join(problems)}: its time would not "
                 "be the shipped tube's")
    for scen, cfg in OURS_SCENARIOS.items():
        r, _ = ours.simulate(name, cfg, ROOT / "specs", ARTIFACTS)
        r.scenario = scen
        # timed as the baselines are: the stages' work in this process, after the imports
        r.extra["offline_process_s"] = r.offline_s
        r.offline_s = synth["total"]
        r.extra["synthesis"] = synth
        out.append(r)
    say("PINSTT done")
    try:
        plan, secs = milp.plan(task)
        for scen in SCENARIOS:
            out += [milp.execute(task, plan, secs, scen, False), milp.execute(task, plan, secs, scen, True)]
    except PinsttError as exc:
        log.append(f"MILP {name}: {exc}")
    say("MILP done")
    out += [mpc.run(task, scen) for scen in SCENARIOS]
    say("MPC done")
    out += [cbf.run(task, scen, bounded) for bounded in (True, False) for scen in SCENARIOS]
    say("CBF done")
    if ppc.covered(task):
        out += [ppc.run(task, scen) for scen in SCENARIOS]
    else:
        log.append(f"PPC {name}: N/A (avoid parts: outside the fragment)")
    try:
        tube = stt.synthesise(task)
        out += [stt.run(task, scen, tube) for scen in SCENARIOS]
    except PinsttError as exc:
        log.append(f"STT {name}: {exc}")
    except ModuleNotFoundError as exc:  # z3 is the optional extra pinstt[compare]
        log.append(f"STT {name}: not run ({exc.name} is not installed: pip install "
                   "'pinstt[compare]')")
    say("STT done")
    g = gradient.optimise(task)
    out += [gradient.run(task, scen, g) for scen in SCENARIOS]
    say("gradient done")
    return out


def _fmt(x: float) -> str:
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


def time_table(results: list[BaselineResult], tasks: list[str]) -> str:
    """Nominal offline / online / total per method and task, the paper's total beside."""
    rows = ["| method | task | offline s | online s | total s | paper total s |",
            "| --- | --- | ---: | ---: | ---: | ---: |"]
    methods = list(dict.fromkeys(r.method for r in results))
    for m in methods:
        for i, t in enumerate(tasks):
            r = next((r for r in results if r.method == m and r.task == t and r.scenario == "nominal"), None)
            paper = PAPER_TIME.get(m, [None] * 4)[TASKS.index(t)] if t in TASKS else None
            if r is None:
                if paper is not None:
                    rows.append(f"| {m} | {t} | – | – | – | {paper} |")
                continue
            rows.append(f"| {m} | {t} | {_fmt(r.offline_s)} | {_fmt(r.online_s)} | "
                        f"{_fmt(r.offline_s + r.online_s)} | {paper if paper is not None else '–'} |")
    return "\n".join(rows)


def synthesis_table(ours_nominal: list[BaselineResult]) -> str:
    """PINSTT's stages in process, its certificate, and the workflow's process times."""
    rows = ["| task | stages in process (s) | total s | certified | same tube as the workflow's "
            "| CLI processes wall s (CPU s) |", "| --- | --- | ---: | --- | --- | ---: |"]
    for r in ours_nominal:
        syn = r.extra["synthesis"]
        stages = " + ".join(f"{k} {v:.2f}" for k, v in syn["seconds"].items())
        same = {True: "yes", False: "NO", None: "–"}[syn["same_tube"]]
        rows.append(f"| {r.task} | {stages} | {syn['total']:.2f} | "
                    f"{'yes' if syn['certified'] else 'NO'} | {same} | "
                    f"{r.extra['offline_process_s']:.1f} ({r.extra['offline_cpu_s']:.1f}) |")
    return "\n".join(rows)


def outcome_table(results: list[BaselineResult]) -> str:
    """Per method and task: max |u_i|, robustness and satisfied in each scenario (paper's max u beside)."""
    scen = list(SCENARIOS)
    rows = ["| method | task | max abs u: " + " / ".join(scen) + " | robustness: " + " / ".join(scen)
            + " | satisfied | online µs/step | paper max u (nominal / disturbed) |",
            "| --- | --- | ---: | ---: | --- | ---: | --- |"]
    keys = list(dict.fromkeys((r.method, r.task) for r in results))
    for method, task in keys:
        runs = {r.scenario: r for r in results if r.method == method and r.task == task}
        get = lambda f: " / ".join(f(runs[s]) if s in runs else "–" for s in scen)  # noqa: E731
        paper = PAPER_UMAX.get(method) if task == "stlcg-1" else None
        step_us = np.mean([r.online_per_step_s for r in runs.values()]) * 1e6
        rows.append(f"| {method} | {task} | {get(lambda r: _fmt(r.max_input))} | "
                    f"{get(lambda r: f'{r.robustness:+.3f}')} | "
                    f"{get(lambda r: 'yes' if r.satisfied else 'NO')} | {step_us:.1f} | "
                    f"{' / '.join(paper) if paper else '–'} |")
    return "\n".join(rows)


def main() -> None:
    global ARTIFACTS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=TASKS)
    parser.add_argument("--save", type=Path, help="write every trajectory to this .npz (for the figures)")
    parser.add_argument("--artifacts", type=Path, default=ARTIFACTS,
                        help="the built cases (default: artifacts/)")
    args = parser.parse_args()
    ARTIFACTS = args.artifacts
    start = time.perf_counter()
    log: list[str] = []
    results = [r for t in args.tasks for r in run_task(t, log)]
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}, "
          f"single-threaded solvers (HiGHS, OSQP, z3, torch CPU); every method timed in this "
          f"process, imports excluded (PINSTT: sample + plan + train + verify, run here)\n")
    print("Computation time (nominal run; MPC: all solves online):\n")
    print(time_table(results, args.tasks))
    print("\nPINSTT offline, stage by stage (in this process), and as the workflow's separate "
          "CLI processes (artifacts/<task>/logs/*.benchmark.tsv: wall, with each process's "
          "Python start-up and imports):\n")
    print(synthesis_table([r for r in results if r.method == "PINSTT (ours)"
                           and r.scenario == "nominal"]))
    print(f"load average when the run ended: {' / '.join(f'{x:.1f}' for x in os.getloadavg())}"
          f" on {os.cpu_count()} cores")
    print("\nInputs and outcome of every closed loop (limit 0.75 per axis; robustness: pinstt's, "
          "on the run at 0.01 s; online: mean over the three runs):\n")
    print(outcome_table(results))
    if log:
        print("\nNot run:\n" + "\n".join(f"- {line}" for line in log))
    notes = sorted({f"- {r.method} / {r.task}: {r.note}" for r in results if r.scenario == "nominal"})
    print("\nSettings per run (nominal):\n" + "\n".join(notes))
    print(f"\nwhole benchmark: {time.perf_counter() - start:.0f} s")
    if args.save:
        arrays = {}
        for i, r in enumerate(results):
            key = f"{r.method}|{r.task}|{r.scenario}"
            arrays[f"x{i}"] = r.trajectory
            arrays[f"u{i}"] = r.inputs
            arrays[f"k{i}"] = np.array(key)
            arrays[f"s{i}"] = np.array([r.offline_s, r.online_s, r.online_per_step_s,
                                        r.robustness, float(r.satisfied), r.max_input])
        np.savez_compressed(args.save, **arrays)


if __name__ == "__main__":
    main()
