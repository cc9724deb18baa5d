"""`pinstt export`: write verified.onnx for a tube whose certificate passed and matches it."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pinstt.artifacts import input_hash, make_meta, read_json, sha256_file
from pinstt.commands.common import check_outputs
from pinstt.errors import ArtifactError, CertificateError
from pinstt.tube.export import export_onnx
from pinstt.tube.store import load_tube


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--tube", required=True, type=Path, help="tube.pt")
    parser.add_argument("--certificate", required=True, type=Path, help="certificate.json")
    parser.add_argument("-o", "--output", required=True, type=Path, help="verified.onnx")
    parser.add_argument("--log", type=Path, help="MCAP log of this run (default: beside the output)")


def run(args: argparse.Namespace) -> int:
    check_outputs(args.output, args.log)
    cert = read_json(args.certificate, "certificate")
    if not cert.get("passed"):
        failed = [c["name"] for c in cert.get("checks", []) if not c.get("passed")]
        raise CertificateError(f"{args.certificate}: certificate did not pass (failed: "
                               f"{', '.join(failed) or 'unknown'}); refusing to export")
    net, tube_meta = load_tube(args.tube)  # first: refuses an unknown format version by name
    tube_hash = sha256_file(args.tube)
    if cert.get("tube_sha256") != tube_hash:
        raise ArtifactError(f"{args.certificate}: certifies a different tube than {args.tube} "
                            "(sha256 mismatch); rerun 'pinstt verify' on this tube")
    spec_hash = input_hash(cert["meta"], "spec")
    if input_hash(tube_meta, "spec") != spec_hash:
        raise ArtifactError(f"{args.tube} and {args.certificate} were made from different specs")
    spec_path = Path(cert["meta"]["inputs"]["spec"]["path"])
    signal_names = ""
    if spec_path.exists() and sha256_file(spec_path) == spec_hash:
        from pinstt.stl import parse_file

        signal_names = ",".join(parse_file(spec_path).layout.names())
    meta = make_meta("onnx", {"tube": args.tube, "certificate": args.certificate},
                     seed=tube_meta.get("seed"))
    metadata = {
        "pinstt_meta": json.dumps(meta),
        "spec_sha256": spec_hash or "",
        "certificate_sha256": sha256_file(args.certificate),
        "tube_sha256": tube_hash,
        "L_c": repr(cert["L_c"]), "L_r": repr(cert["L_r"]),
        "horizon": repr(cert["horizon"]),
        "signal_names": signal_names,
        "format_version": str(meta["format_version"]),
        "pinstt_version": meta["pinstt_version"],
    }
    # dense check: 8 points per grid cell, the cells' ends included
    grid = np.linspace(0.0, cert["horizon"], 8 * int(round(cert["horizon"] / cert["grid_spacing"])) + 1)
    worst = export_onnx(net, args.output, metadata, grid, tolerance=float(cert["tolerance"]))
    from pinstt.commands.common import write_stage_log

    write_stage_log(args.log or args.output.with_suffix(".mcap"),
                    make_meta("log", {"onnx": args.output}, stage="export"), "/export/check",
                    [{"max_abs_difference": worst, "tolerance": float(cert["tolerance"]),
                      "check_points": int(grid.size), "metadata": metadata}])
    print(f"{args.output}: exported; onnxruntime matches the certified tube to {worst:.2e} "
          f"(tolerance {cert['tolerance']:g})")
    return 0
