"""`pinstt sample`: the collocation set of a case -> collocation.npz."""

from __future__ import annotations

import argparse
from pathlib import Path

from pinstt.certify.collocation import make_collocation, write_collocation
from pinstt.commands.common import (add_case_argument, add_output_argument, case_files,
                                    case_inputs, conventional_output, stage_outputs,
                                    write_stage_log)
from pinstt.files.artifacts import make_meta
from pinstt.pipeline.preflight import load_case_and_spec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    add_output_argument(parser, "collocation.npz to write", "artifacts/<case>/collocation.npz")
    parser.add_argument("--log", type=Path, help="MCAP log of this run (default: beside the output)")


def run(args: argparse.Namespace) -> int:
    args.output = conventional_output(args, "artifacts/<case>/collocation.npz")
    case, spec = load_case_and_spec(args.case)
    log_path = args.log or args.output.with_suffix(".mcap")
    outputs = stage_outputs({"collocation": args.output, "log": log_path}, case_files(case))
    coll = make_collocation(spec, case.tube, str(case.path))
    meta = make_meta("collocation", case_inputs(case), seed=None, grid_spacing=coll.spacing,
                     eps=coll.eps, time_points=int(coll.t.size), ball_samples=int(coll.lam.size))
    with outputs:
        write_collocation(args.output, coll, meta)
        write_stage_log(log_path, make_meta("log", {"collocation": args.output}, stage="sample"),
                        "/sample/collocation",
                        [{"time_points": int(coll.t.size), "grid_spacing": coll.spacing,
                          "eps": coll.eps, "eps_time": coll.eps_time,
                          "ball_samples": int(coll.lam.size), "t": coll.t.tolist()}])
    print(f"{args.output}: {coll.t.size} time points (spacing {coll.spacing:g} s), "
          f"{coll.lam.size} ball samples, covering radius eps = {coll.eps:.4g}")
    return 0
