"""The paper's Sec. 5 case studies, re-measured: synthesis time, controller time, margins.

    python benchmarks/paper_cases.py [--cases quadrotor omnibot franka formation]

Needs each case's tube (``snakemake --cores 1 artifacts/<case>/verified.onnx``; franka takes
minutes). Offline: sample + plan + train + verify, run again in this process and timed as
benchmarks/compare_methods.py times every method (the stages' own work, imports excluded; the
tube must come out weight for weight the workflow's own), and as the workflow's separate CLI
processes (``artifacts/<case>/logs/*.benchmark.tsv``, start-ups included); ``--processes-only``
skips the in-process run (franka's takes minutes). Online: the controller's own measured time
per step in the nominal scenario; the paper's offline (RTX 3080 Ti) and online figures beside.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the built cases (``--artifacts``)
ARTIFACTS = ROOT / "artifacts"
sys.path.insert(0, str(ROOT))

from pinstt.baselines import ours  # noqa: E402
from pinstt.errors import PinsttError  # noqa: E402

CASES = ["quadrotor", "omnibot", "franka", "formation"]
#: Paper Sec. 5: offline s, online µs per step.
PAPER = {"omnibot": (51.41, 3.17), "quadrotor": (5.284, 3.41), "franka": (60.0, 5.42),
         "formation": (59.5, 3.17)}


def in_process_text(case: str, paper_off: float) -> str:
    """The case's offline stages run here (ours.synthesise): their times, against the paper's,
    and whether the tube is certified and the workflow's own; or why they failed."""
    try:
        syn = ours.synthesise(case, ROOT / "specs", ARTIFACTS)
    except PinsttError as exc:
        return f"failed: {str(exc).splitlines()[0][:120]}"
    same = {True: "same tube", False: "OTHER tube", None: "no workflow tube"}[syn["same_tube"]]
    return (" + ".join(f"{k} {v:.2f}" for k, v in syn["seconds"].items())
            + f" = **{syn['total']:.2f}** ({syn['total'] / paper_off:.2f}× paper; "
            + f"{'certified' if syn['certified'] else 'NOT certified'}, {same})")


def row(case: str, in_process: bool) -> str:
    """One table row (or the reason there is none)."""
    paper_off, paper_on = PAPER[case]
    stages = ours.stage_seconds(case, ARTIFACTS)
    off = ours.offline_seconds(case, ARTIFACTS)
    cpu = ours.offline_seconds(case, ARTIFACTS, "cpu_time")
    off_text = f"{off:.1f} ({cpu:.1f} CPU)" if stages else "–"
    here = in_process_text(case, paper_off) if in_process else "–"
    try:
        r, _ = ours.simulate(case, "nominal", ROOT / "specs", ARTIFACTS)
    except PinsttError as exc:
        export_log = ARTIFACTS / case / "logs" / "export.log"
        why = str(exc).splitlines()[0]
        if export_log.is_file() and export_log.read_text().strip():
            why = f"export failed: {export_log.read_text().strip().splitlines()[0][:160]}"
        return (f"| {case} | {here} | {_stage_text(stages)} = {off_text} | {paper_off:g} | – | "
                f"{paper_on:g} | – | – | – | – | not run: {why} |")
    return (f"| {case} | {here} | {_stage_text(stages)} = {off_text} | {paper_off:g} | "
            f"{r.online_per_step_s * 1e6:.1f} | {paper_on:g} | {r.extra['max_u_ratio']:.3f} | "
            f"{r.extra['min_margin']:+.4f} | {r.robustness:+.3f} | "
            f"{'yes' if r.satisfied else 'NO'} | tracking {'proven' if r.extra['tracking_proven'] else 'not proven'} |")


def _stage_text(stages: dict[str, float]) -> str:
    return " + ".join(f"{k} {stages[k]:.1f}" for k in ours.OFFLINE_STAGES if k in stages) or "not built"


def main() -> None:
    global ARTIFACTS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", default=CASES, choices=CASES)
    parser.add_argument("--processes-only", action="store_true",
                        help="do not rerun the offline stages in this process")
    parser.add_argument("--artifacts", type=Path, default=ARTIFACTS,
                        help="the built cases (default: artifacts/)")
    args = parser.parse_args()
    ARTIFACTS = args.artifacts
    print(f"machine: {platform.processor() or platform.machine()}, CPU only, one thread per stage; "
          f"load average {' / '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores\n")
    print("| case | offline in process (s) | offline as CLI processes (s) | paper offline s "
          "| online µs/step | paper online µs | max abs u / limit | min tube margin m | robustness "
          "| satisfied | note |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |")
    for case in args.cases:
        print(row(case, not args.processes_only), flush=True)


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
