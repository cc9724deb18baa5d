"""`pinstt verify`: prove a tube over continuous time -> certificate.json (exit 4 on failure)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pinstt.certify.certificate import build_certificate
from pinstt.certify.checks import watch_checks
from pinstt.certify.verify import Verification, verify_tube
from pinstt.commands.common import (add_case_argument, add_output_argument, case_files,
                                    case_inputs, conventional_output, stage_outputs)
from pinstt.commands.tables import check_table
from pinstt.errors import CertificateError
from pinstt.files.artifacts import check_upstream, make_meta, sha256_file, write_json
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.tube.store import load_tube
from pinstt.util.progress import Progress


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    parser.add_argument("--tube", required=True, type=Path, help="tube.npz")
    add_output_argument(parser, "certificate.json to write", "artifacts/<case>/certificate.json")
    parser.add_argument("--log", type=Path, help="MCAP verification log (default: beside output)")
    parser.add_argument("--quiet", action="store_true", help="no progress of the checks")
    parser.add_argument("--require-tracking", action="store_true",
                        help="exit 4 unless the tracking part is proven as well (the tube part "
                             "alone is what a verified.onnx needs)")


def summary(v: Verification) -> str:
    """One screen: each check with margin and pass/fail."""
    lines = check_table({"part": c.part, "name": c.name, "required": c.required,
                         "proven": c.proven, "margin": c.margin, "passed": c.passed}
                        for c in v.checks)
    lines.append(tracking_line(v))
    p = v.paper_condition
    lines.append(f"paper Thm 3.3 (eta_hat + L eps <= 0): {p['value']:+.4g} "
                 f"({'holds' if p['holds'] else 'does not hold'}; informational)")
    return "\n".join(lines)


def tracking_line(v: Verification) -> str:
    """One line a person reads: is the closed loop proven to stay in the tube?"""
    law = v.tracking.get("law", "?")
    if v.tracking_proven:
        a_r = v.tracking.get("a_r_bar_proven")
        extra = f"; proven |dv_r/dt| <= {max(a_r):.4g}" if a_r else ""
        from pinstt.certify.tracking import start_set_line

        model = v.tracking.get("model_class")   # an arm's proof states its own model class
        if isinstance(model, dict):
            about = ", ".join(f"{k} {val}" for k, val in model.items())
            return f"tracking: PROVEN ({law} law, dt = {v.tracking.get('dt')} s, model class {about})"
        return (f"tracking: PROVEN ({law} law, dt = {v.tracking.get('dt')} s, model class "
                f"wbar = {v.tracking.get('w_bar')}, mass ratio {v.tracking.get('mass_ratio')}{extra})"
                f"\n  {start_set_line(v.tracking.get('start_set'))}")
    short = ", ".join(f"{c.name} short by {-c.margin:.4g}" for c in v.failed("tracking"))
    reason = v.tracking.get("reason")
    return f"tracking: NOT PROVEN ({law} law): {reason or short}"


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
    args.output = conventional_output(args, "artifacts/<case>/certificate.json")
    case, spec = load_case_and_spec(args.case)
    log_path = args.log or args.output.with_suffix(".mcap")
    outputs = stage_outputs({"certificate": args.output, "log": log_path},
                            {**case_files(case), "tube": args.tube})
    net, tube_meta = load_tube(args.tube)
    inputs = case_inputs(case)
    check_upstream(tube_meta, args.tube, inputs)
    with Progress(None, "verify", unit="check", enabled=not args.quiet) as bar, \
            watch_checks(lambda c: bar.update(1, f"{c.part} {c.name} {'ok' if c.passed else 'FAILED'}")):
        result = verify_tube(net, spec, case)
    meta = make_meta("certificate", {**inputs, "tube": args.tube}, seed=tube_meta.get("seed"))
    certificate = build_certificate(result, spec, case, meta, sha256_file(args.tube), net)
    with outputs:
        write_json(args.output, certificate)
        write_verification_log(log_path, result,
                               make_meta("log", {"certificate": args.output}, stage="verify"))
    print(summary(result))
    if not result.passed:
        failed = ", ".join(f"{c.name} (margin {c.margin:+.4g})" for c in result.failed())
        raise CertificateError(f"{args.output}: the tube is NOT certified; failed: {failed}. "
                               "No verified.onnx can be exported from it.")
    tube_checks = [c for c in result.checks if c.part == "tube"]
    print(f"{args.output}: tube certified (all {len(tube_checks)} tube checks passed); "
          f"tracking {'proven' if result.tracking_proven else 'NOT proven'}", file=sys.stdout)
    if args.require_tracking and not result.tracking_proven:
        raise CertificateError(f"{args.output}: the tracking part is NOT proven "
                               "(--require-tracking); see the tracking lines above")
    return 0
