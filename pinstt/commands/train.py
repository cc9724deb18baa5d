"""`pinstt train`: train the tube network of a case -> tube.npz (+ an MCAP training log)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from pinstt.case.config import CaseConfig
from pinstt.certify.collocation import Collocation, read_collocation
from pinstt.commands.common import (add_case_argument, add_output_argument, case_files,
                                    case_inputs, conventional_output, stage_outputs)
from pinstt.errors import ArtifactError, InfeasibleError, NoTubeFoundError
from pinstt.files.artifacts import check_upstream, make_meta
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.stl.ir import Spec
from pinstt.tube.store import save_tube
from pinstt.tube.train import TrainReport, train
from pinstt.util.progress import plural


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    parser.add_argument("--collocation", required=True, type=Path, help="collocation.npz")
    add_output_argument(parser, "tube.npz to write", "artifacts/<case>/tube.npz")
    parser.add_argument("--log", type=Path, help="MCAP training log (default: beside the output)")
    parser.add_argument("--seed", type=int, help="override training.seed")
    parser.add_argument("--plan", type=Path, help="plan.npz of 'pinstt plan' (for warm_start: plan)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def write_training_log(path: Path, report: TrainReport, meta: dict[str, Any]) -> None:
    """Loss terms and worst robustness per epoch, tube snapshots, and each run of the verifier's
    checks (what was short, which target moved), as an MCAP log."""
    from pinstt.sim.mcap_log import McapLog

    with McapLog(path, metadata=meta) as log:
        for row in report.history:
            log.write("/train/loss", row["epoch"] * 1e-3, row)
        for snap in report.snapshots:
            log.write("/train/tube", snap["epoch"] * 1e-3, snap)
        for entry in report.certification.get("rounds", []):  # the verifier's checks, per run
            log.write("/train/self_check", entry["epoch"] * 1e-3, entry)


def self_check_line(certification: dict[str, Any]) -> str:
    """What training's own run of the verifier's checks found, in a few words."""
    rounds = certification.get("rounds", [])
    tracking = certification.get("tracking")
    part = {True: "tube part and tracking part pass", False: "tube part passes, tracking part "
            "does not", None: "tube part passes"}[tracking]
    seconds = sum(r.get("seconds", 0.0) for r in rounds)
    return f"the verifier's checks: {part} (run {plural(len(rounds), 'time')}, {seconds:.2f} s)"


def check_grid(coll: Collocation, spec: Spec, case: CaseConfig, path: Path) -> None:
    """Refuse a collocation whose time grid is not this case's (spacing, horizon)."""
    spacing = float(case.tube["grid_spacing"])
    points = int(round(spec.horizon / spacing)) + 1
    if not (math.isclose(coll.spacing, spacing, rel_tol=1e-9) and coll.t.size == points
            and math.isclose(float(coll.t[-1]), spec.horizon, rel_tol=1e-9)):
        raise ArtifactError(f"{path}: its time grid ({coll.t.size} points of {coll.spacing:g} s up "
                            f"to {float(coll.t[-1]):g} s) is not this case's ({points} points of "
                            f"{spacing:g} s up to {spec.horizon:g} s); rerun 'pinstt sample'")


def tube_bytes(case: CaseConfig, spec: Spec) -> int:
    """A floor on the size of this case's tube.npz: its float64 weights and a little JSON."""
    width, depth = int(case.tube["width"]), int(case.tube["depth"])
    weights = width + width * width * max(depth - 1, 0) + width * depth + (width + 1) * (
        spec.layout.dim + 1)
    return 8 * weights + 4 * 1024


def run(args: argparse.Namespace) -> int:
    args.output = conventional_output(args, "artifacts/<case>/tube.npz")
    case, spec = load_case_and_spec(args.case)
    log_path = args.log or args.output.with_suffix(".train.mcap")
    outputs = stage_outputs({"tube": args.output, "log": log_path},
                            {**case_files(case), "collocation": args.collocation,
                             "plan": args.plan},
                            need={"tube": tube_bytes(case, spec)})
    if args.seed is not None:
        case.training["seed"] = args.seed
    coll, coll_meta = read_collocation(args.collocation)
    inputs = case_inputs(case)
    check_upstream(coll_meta, args.collocation, inputs)
    check_grid(coll, spec, case, args.collocation)
    if args.plan is not None:
        from pinstt.plan.store import read_plan

        stored, plan_meta = read_plan(args.plan)
        check_upstream(plan_meta, args.plan, inputs)
        inputs = {**inputs, "plan": args.plan}
        plan_failed = stored is None
        if stored is None:  # 'pinstt plan --optional' found none: start without a warm start
            if case.training.get("warm_start") == "plan":
                raise ArtifactError(f"{args.plan}: holds no plan (the planner found none) but "
                                    f"{case.path} asks for training.warm_start: plan")
            args.plan = None
    else:
        plan_failed = False
    seed = int(case.training["seed"])
    if not args.quiet:  # what the settings left out, as training will use it
        from pinstt.commands.design import derived_values

        print("train: values in use: " + ", ".join(
            f"{v['key']} = {v['value']}{' ' + v['unit'] if v['unit'] else ''} ({v['source']})"
            for v in derived_values(case)), file=sys.stderr)
    try:
        net, report = train(spec, case, coll, progress=not args.quiet, plan=args.plan,
                            plan_failed=plan_failed)
    except (InfeasibleError, NoTubeFoundError) as exc:
        report = getattr(exc, "report", None)
        if report is not None:  # the log of a failed run stays for review
            outcome = "infeasible" if isinstance(exc, InfeasibleError) else "no tube found"
            meta = make_meta("log", {**inputs, "collocation": args.collocation}, seed=seed,
                             stage="train", outcome=outcome)
            with outputs:
                write_training_log(log_path, report, meta)
        raise
    meta = make_meta("tube", {**inputs, "collocation": args.collocation}, seed=seed,
                     epochs=report.epochs, train_seconds=round(report.seconds, 3),
                     robustness_lower_bound=report.robustness, eta_hat=report.eta_hat,
                     robustness_mode=case.tube["robustness"], terms=report.terms,
                     self_check=report.certification)
    with outputs:
        save_tube(args.output, net, meta)
        write_training_log(log_path, report, make_meta("log", {"tube": args.output}, seed=seed,
                                                        stage="train", outcome="trained"))
    print(f"{args.output}: trained in {plural(report.epochs, 'epoch')} ({report.seconds:.2f} s); "
          f"worst-case robustness lower bound {report.robustness:+.4f}; "
          f"{self_check_line(report.certification)}", file=sys.stdout)
    return 0
