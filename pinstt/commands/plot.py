"""`pinstt plot RUN.mcap`: the paper's figures (PNG) from a simulation log alone."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN.mcap")
    parser.add_argument("-o", "--output-dir", type=Path,
                        help="folder for the PNGs (default: <run>_figures beside each log)")


def run(args: argparse.Namespace) -> int:
    from pinstt.artifacts import check_meta
    from pinstt.errors import ArtifactError
    from pinstt.sim.mcap_log import read_metadata
    from pinstt.sim.plot import plot_run

    for mcap in args.runs:
        if not mcap.exists():
            raise ArtifactError(f"{mcap}: no such log")
        try:
            meta = read_metadata(mcap)
        except Exception:  # noqa: BLE001 - corrupt file: plot_run reports it clearly
            meta = {}
        if "format_version" in meta:  # a pinstt log: refuse a format this pinstt cannot read
            check_meta(meta, "log", mcap)
        out = args.output_dir or mcap.with_name(mcap.stem + "_figures")
        for png in plot_run(mcap, out):
            print(png)
    return 0
