"""`pinstt plan`: a trajectory satisfying the case's spec within its limits -> plan.npz."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from pinstt.commands.common import (add_case_argument, add_output_argument, case_files,
                                    case_inputs, conventional_output, stage_outputs)
from pinstt.errors import ConfigError, InfeasibleError, PinsttError, PlanNotFoundError
from pinstt.files.artifacts import make_meta
from pinstt.pipeline.preflight import load_case_and_spec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    add_output_argument(parser, "plan.npz to write", "artifacts/<case>/plan.npz")
    parser.add_argument("--log", type=Path, help="MCAP log of this run (default: beside the output)")
    parser.add_argument("--time-limit", type=float, help="override plan.time_limit (s)")
    parser.add_argument("--segments", type=int, nargs="+", help="override plan.segments")
    parser.add_argument("--floor", type=float, help="override plan.robustness_floor")
    parser.add_argument("--quiet", action="store_true", help="no line per solve")
    parser.add_argument("--optional", action="store_true",
                        help="when no plan is found (or the encoding cannot express the spec), "
                             "write a plan.npz that says so and exit 0: training then starts "
                             "without a warm start (the workflow's default warm start); a "
                             "task proven infeasible still exits 3")


#: how each encoding's plan is timed (recorded in plan.npz's provenance)
TIMING = {"rest": "rest to rest on every moving segment (trapezoidal speed profile); dwell "
                  "segments hold still",
          "smooth": "C1 quadratic spline on a fixed grid (knots every piece, velocity "
                    "continuous, acceleration constant on each piece)"}


def _attempts(attempts: list[Any]) -> list[dict[str, Any]]:
    return [{"encoding": a.encoding, "segments": a.segments, "floor": a.floor, "status": a.status,
             "seconds": round(a.seconds, 4), "robustness": a.robustness, **a.size}
            for a in attempts]


def write_plan_log(path: Path, meta: dict[str, Any], attempts: list[Any], result: Any = None,
                   outcome: str | None = None) -> None:
    """Every solve on /plan/attempt; the plan's path (time, position, velocity) on /plan/path;
    the outcome in words on /plan/outcome (also when no solve ran, e.g. a proof of
    infeasibility before any), so the log is never empty."""
    from pinstt.sim.mcap_log import McapLog

    with McapLog(path, metadata=meta) as log:
        log.write("/plan/outcome", 0.0, {"outcome": meta.get("outcome", ""),
                                         "message": outcome or "", "solves": len(attempts)})
        for i, row in enumerate(_attempts(attempts)):
            log.write("/plan/attempt", float(i), row)
        if result is not None:
            stride = max(1, len(result.t) // 2000)
            for k in range(0, len(result.t), stride):
                log.write("/plan/path", float(result.t[k]),
                          {"t": float(result.t[k]), "x": result.x[k].tolist(),
                           "v": result.v[k].tolist()})


def run(args: argparse.Namespace) -> int:
    args.output = conventional_output(args, "artifacts/<case>/plan.npz")
    from pinstt.plan.search import plan
    from pinstt.plan.store import write_plan

    case, spec = load_case_and_spec(args.case)
    overrides = {"time_limit": args.time_limit, "segments": args.segments,
                 "robustness_floor": args.floor}
    log_path = args.log or args.output.with_suffix(".mcap")
    outputs = stage_outputs({"plan": args.output, "log": log_path}, case_files(case))
    inputs = case_inputs(case)
    from pinstt.plan.search import planned_tries
    from pinstt.util.progress import Progress

    tries = planned_tries(spec, case, overrides)
    # a line per solve in a log (every=0), a bar over the segment counts on a terminal
    bar = Progress(tries, "plan", unit="solve", enabled=not args.quiet, every=0.0)
    try:
        with bar:
            result = plan(spec, case, overrides=overrides, progress=lambda line: bar.update(1, line))
            bar.finish()  # a plan found before the last segment count: the search is complete
    except PinsttError as exc:
        attempts = getattr(exc, "attempts", None) or []
        outcome = "infeasible" if isinstance(exc, InfeasibleError) else "no plan"
        # a proof of infeasibility (exit 3) stops the workflow also where the plan is optional:
        # training could only prove it again
        optional = args.optional and isinstance(exc, (PlanNotFoundError, ConfigError))
        with outputs:
            write_plan_log(log_path, make_meta("log", inputs, stage="plan", outcome=outcome),
                           attempts, outcome=str(exc))
            if optional:
                from pinstt.plan.store import write_no_plan

                write_no_plan(args.output, str(exc),
                              make_meta("plan", inputs, seed=None, found=False))
        if not optional:
            raise
        print(f"{args.output}: no plan ({exc}); training starts without a warm start")
        return 0
    meta = make_meta("plan", inputs, seed=None, segments=result.segments,
                     robustness=result.robustness, robustness_floor=result.floor,
                     check_dt=result.dt, solve_seconds=round(result.seconds, 4),
                     velocity_limit=result.vmax.tolist(), acceleration_limit=result.amax.tolist(),
                     peak_velocity=result.peak_velocity.tolist(),
                     peak_acceleration=result.peak_acceleration.tolist(),
                     encoding=result.encoding, timing=TIMING[result.encoding],
                     attempts=_attempts(result.attempts))
    what = "segments" if result.encoding == "rest" else "smooth pieces"
    with outputs:
        write_plan(args.output, result, meta)
        write_plan_log(log_path, make_meta("log", {"plan": args.output}, stage="plan",
                                           outcome="planned"), result.attempts, result,
                       outcome=f"{result.segments} {what}, robustness {result.robustness:+.4g}")
    print(f"{args.output}: {result.segments} {what} in {result.seconds:.2f} s; robustness of "
          f"the sampled plan {result.robustness:+.4f} (floor {result.floor:.4g}, dt {result.dt:g} s);"
          f" peak |v| {result.peak_velocity.max():.3g} m/s (limit {result.vmax.max():.3g}), "
          f"peak |a| {result.peak_acceleration.max():.3g} m/s^2 (limit {result.amax.max():.3g})")
    return 0
