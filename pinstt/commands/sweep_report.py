"""`pinstt sweep-report`: one results table for a whole sweep, written as TSV and printed."""

from __future__ import annotations

import argparse
from pathlib import Path

from pinstt.commands.common import stage_outputs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `pinstt sweep-report`."""
    parser.add_argument("--sweep", required=True, type=Path, help="sweep file, e.g. config/sweep.yaml")
    parser.add_argument("--root", type=Path, default=None,
                        help="folder of the variants (default artifacts/sweep)")
    parser.add_argument("-o", "--output", type=Path, help="TSV file to write (default: print only)")


def run(args: argparse.Namespace) -> int:
    """Collect every variant's row (a failed or missing variant is a row too) and report them."""
    from pinstt.files.outputs import atomic_path
    from pinstt.pipeline.sweep import SWEEP_ROOT, load_sweep, to_text, to_tsv, variant_row

    outputs = stage_outputs({"table": args.output}, {"sweep file": args.sweep})
    sweep = load_sweep(args.sweep)
    root = args.root or SWEEP_ROOT
    rows = [variant_row(sweep, v, root) for v in sweep.variants]
    if args.output is not None:
        with outputs, atomic_path(args.output) as tmp:
            tmp.write_text(to_tsv(rows))
    print(to_text(rows) + (f"\ntable: {args.output}" if args.output else ""))
    return 0
