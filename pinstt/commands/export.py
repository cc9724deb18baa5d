"""`pinstt export`: write verified.onnx (and/or the C controller) for a tube whose certificate
is re-derived exactly.

The certificate file is not trusted: the verification is re-run on the tube with the current
spec and settings and every field of the fresh certificate is compared with the file; the ONNX
metadata is filled from the fresh one (docs/custody.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pinstt.certify.certificate import differences, load_certificate
from pinstt.certify.custody import (WEIGHTS_KEY, check_certificate_inputs, derived_metadata,
                                    rederive)
from pinstt.certify.export import export_onnx
from pinstt.certify.float32 import float32_cells
from pinstt.commands.common import case_files, case_inputs, stage_outputs
from pinstt.errors import ArtifactError, CertificateError
from pinstt.files.artifacts import make_meta, sha256_file
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.tube.store import load_tube


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tube", required=True, type=Path, help="tube.npz")
    parser.add_argument("--certificate", required=True, type=Path, help="certificate.json")
    parser.add_argument("--case", required=True, type=Path, metavar="YAML",
                        help="case settings to re-verify against (required: the path the "
                             "certificate records is never opened unless you name it)")
    parser.add_argument("-o", "--output", type=Path,
                        help="verified.onnx to write (default: beside the certificate, unless "
                             "only --controller is given)")
    parser.add_argument("--controller", type=Path, metavar="DIR",
                        help="also (or only) write the C controller there: controller.c and "
                             "controller.h (docs/controller-on-robot.md)")
    parser.add_argument("--log", type=Path, help="MCAP log of this run (default: beside the output)")


def onnx_bytes(net: object) -> int:
    """A floor on the model's size: float32 graph weights plus their float64 JSON copy (at
    least 17 characters a number)."""
    from pinstt.certify.params import net_params, state_arrays

    count = sum(int(a.size) for a in state_arrays(net_params(net)).values())
    return (4 + 17) * count + 4 * 1024


def run(args: argparse.Namespace) -> int:
    if args.output is None and args.controller is None:
        args.output = args.certificate.parent / "verified.onnx"
    if args.log is None:
        args.log = (args.output.with_suffix(".mcap") if args.output is not None
                    else args.controller / "export.mcap")
    log_path = args.log
    written = {"model": args.output, "log": log_path}
    if args.controller is not None:
        written.update({"controller source": args.controller / "controller.c",
                        "controller header": args.controller / "controller.h"})
    given = {"tube": args.tube, "certificate": args.certificate, "case settings": args.case}
    stage_outputs(written, given)  # refused before any work
    cert = load_certificate(args.certificate)
    if cert.get("passed") is not True:
        checks = cert.get("checks") if isinstance(cert.get("checks"), list) else []
        failed = [str(c.get("name")) for c in checks if isinstance(c, dict) and not c.get("passed")]
        raise CertificateError(f"{args.certificate}: certificate did not pass (failed: "
                               f"{', '.join(failed) or 'unknown'}); refusing to export")
    net, tube_meta = load_tube(args.tube)  # first: refuses an unknown format version by name
    tube_hash = sha256_file(args.tube)
    if cert.get("tube_sha256") != tube_hash:
        raise ArtifactError(f"{args.certificate}: certifies a different tube than {args.tube} "
                            "(sha256 mismatch); rerun 'pinstt verify' on this tube")
    case, spec = load_case_and_spec(args.case)
    outputs = stage_outputs(written, {**given, **case_files(case)},
                            need={"model": onnx_bytes(net)})
    inputs = case_inputs(case)
    check_certificate_inputs(cert, args.certificate, tube_meta, args.tube, inputs)

    fresh = rederive(net, spec, case, cert["meta"], tube_hash)
    if not fresh.passed:
        raise CertificateError(f"{args.certificate}: re-running the verification on {args.tube} "
                               f"fails ({', '.join(fresh.failed)}); refusing to export")
    diffs = differences({k: v for k, v in fresh.certificate.items() if k != "meta"},
                        {k: v for k, v in cert.items() if k != "meta"})
    if diffs:
        shown = "; ".join(diffs[:8]) + (f"; and {len(diffs) - 8} more" if len(diffs) > 8 else "")
        raise ArtifactError(f"{args.certificate}: does not match a re-derivation of the "
                            f"certificate ({len(diffs)} field(s) differ: {shown}); it was edited or "
                            "made by another pinstt: rerun 'pinstt verify'; refusing to export")
    good = fresh.certificate  # from here on only the re-derived values are used
    meta = make_meta("onnx", {"tube": args.tube, "certificate": args.certificate, **inputs},
                     seed=tube_meta.get("seed"))
    metadata = {
        **derived_metadata(net, spec, case, good),
        "pinstt_meta": json.dumps(meta),
        "case_path": str(case.path),
        "certificate_sha256": sha256_file(args.certificate),
        "tube_sha256": tube_hash,
        "format_version": str(meta["format_version"]),
        "pinstt_version": meta["pinstt_version"],
    }
    horizon, spacing, tol = float(good["horizon"]), float(good["grid_spacing"]), float(good["tolerance"])
    cells = float32_cells(horizon, spacing)
    probe = np.linspace(0.0, horizon, 4 * int(round(horizon / spacing)) + 1)  # a test of the bound
    from pinstt.commands.common import write_stage_log

    with outputs:  # the model, the controller and the log land together
        record: dict = {"tolerance": tol, "bound_cells": cells, "probe_points": int(probe.size),
                        "metadata": {k: v for k, v in metadata.items() if k != WEIGHTS_KEY}}
        if args.controller is not None:  # first: its compile check needs no ONNX file
            c_check = _export_controller(args, net, case, spec, good, metadata, probe, tol, cells)
            record["controller"] = {"folder": str(args.controller), "float32_error_bound":
                                    c_check.bound, "observed_max_difference": c_check.observed,
                                    "input_difference_over_bound": c_check.worst_input_ratio}
            print(f"{args.controller}: C controller written (controller.c, controller.h); its "
                  f"float32 tube proven <= {c_check.bound:.3g} (observed {c_check.observed:.2e}); "
                  f"input within {c_check.worst_input_ratio:.2g} of its bound to the Python "
                  "controller at random states")
        if args.output is not None:
            check = export_onnx(net, args.output, metadata, probe, tolerance=tol, cells=cells)
            record.update({"float32_error_bound": check.bound, "bound_where": check.bound_where,
                           "observed_max_difference": check.observed})
            print(f"{args.output}: exported; certificate re-derived ({len(good['checks'])} checks "
                  f"match); float32 error proven <= {check.bound:.3g} over {cells} cells (observed "
                  f"{check.observed:.2e}; tolerance {tol:g})")
        made = {"onnx": args.output} if args.output is not None else {}
        if args.controller is not None:
            made["controller"] = args.controller / "controller.c"
        write_stage_log(args.log, make_meta("log", made, stage="export"), "/export/check", [record])
    return 0


def _export_controller(args: argparse.Namespace, net, case, spec, good: dict,  # noqa: ANN001
                       metadata: dict, probe: np.ndarray, tol: float, cells: int):
    """Write the C controller of the certified tube (pinstt.ccode.export)."""
    from pinstt.ccode.export import case_controller, export_c
    from pinstt.certify.params import net_params
    from pinstt.files.artifacts import FORMAT_VERSIONS

    plant, controller = case_controller(case, spec)
    provenance = {k: metadata[k] for k in ("spec_sha256", "case_sha256", "case_path",
                                           "certificate_sha256", "tube_sha256",
                                           "weights_sha256", "tolerance", "tracking",
                                           "pinstt_version")}
    provenance.update({"kind": "controller", "format_version": FORMAT_VERSIONS["controller"],
                       "case": case.name, "horizon": repr(float(good["horizon"])),
                       "law": controller.describe().get("law", "arm task-space")})
    return export_c(net_params(net), args.controller, controller, plant, provenance, probe,
                    tol, cells)
