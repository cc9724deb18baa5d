"""`pinstt verify`: prove a tube over continuous time -> certificate.json (exit 4 on failure)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pinstt.artifacts import make_meta, sha256_file, write_json
from pinstt.commands.common import (add_case_argument, case_inputs, check_outputs, check_upstream,
                                    load_case_and_spec)
from pinstt.errors import CertificateError
from pinstt.tube.store import load_tube
from pinstt.tube.verify import Verification, verify_tube


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    parser.add_argument("--tube", required=True, type=Path, help="tube.pt")
    parser.add_argument("-o", "--output", required=True, type=Path, help="certificate.json")
    parser.add_argument("--log", type=Path, help="MCAP verification log (default: beside output)")


def summary(v: Verification) -> str:
    """One screen: each check with margin and pass/fail."""
    lines = [f"{'check':<18} {'required':>12} {'proven':>12} {'margin':>12}  result"]
    for c in v.checks:
        lines.append(f"{c.name:<18} {c.required:>12.5g} {c.proven:>12.5g} {c.margin:>+12.4g}  "
                     f"{'ok' if c.passed else 'FAILED'}")
    p = v.paper_condition
    lines.append(f"paper Thm 3.3 (eta_hat + L eps <= 0): {p['value']:+.4g} "
                 f"({'holds' if p['holds'] else 'does not hold'}; informational)")
    return "\n".join(lines)


def write_verification_log(path: Path, v: Verification, meta: dict) -> None:
    """Per-cell bounds of each proof and the robustness lower bound on the grid, as MCAP."""
    from pinstt.sim.mcap_log import McapLog

    with McapLog(path, metadata=meta) as log:
        for name, cells in v.cells.items():
            for lo, hi, bound in zip(cells["t_lo"], cells["t_hi"], cells["bound"]):
                log.write(f"/verify/{name}", (lo + hi) / 2,
                          {"t_lo": float(lo), "t_hi": float(hi), "bound": float(bound)})
        for t, lo in zip(v.grid, v.robustness_lo):
            log.write("/verify/robustness_lower_bound", float(t),
                      {"t": float(t), "lower_bound": float(lo)})
        log.write("/verify/certificate", 0.0,
                  {"passed": v.passed, "checks": [c.as_json() for c in v.checks]})


def run(args: argparse.Namespace) -> int:
    case, spec = load_case_and_spec(args.case)
    check_outputs(args.output, args.log)
    net, tube_meta = load_tube(args.tube)
    inputs = case_inputs(case)
    check_upstream(tube_meta, args.tube, inputs)
    result = verify_tube(net, spec, case)
    meta = make_meta("certificate", {**inputs, "tube": args.tube}, seed=tube_meta.get("seed"))
    certificate = {
        "meta": meta,
        "passed": result.passed,
        "tube_sha256": sha256_file(args.tube),
        "tolerance": result.tolerance,
        "grid_spacing": result.grid_spacing,
        "inflation": result.inflation,
        "horizon": spec.horizon,
        "L_c": float(case.tube["L_c"]),
        "L_r": float(case.tube["L_r"]),
        "checks": [c.as_json() for c in result.checks],
        "paper_condition": result.paper_condition,
    }
    write_json(args.output, certificate)
    write_verification_log(args.log or args.output.with_suffix(".mcap"), result,
                           make_meta("log", {"certificate": args.output}, stage="verify"))
    print(summary(result))
    if not result.passed:
        failed = ", ".join(f"{c.name} (margin {c.margin:+.4g})" for c in result.failed())
        raise CertificateError(f"{args.output}: the tube is NOT certified; failed: {failed}. "
                               "No verified.onnx can be exported from it.")
    print(f"{args.output}: all {len(result.checks)} checks passed", file=sys.stdout)
    return 0
