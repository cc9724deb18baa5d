"""`pinstt plot RUN.mcap`: the paper's figures (PNG) from a simulation log alone."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN.mcap",
                        help="simulation logs written by pinstt simulate (sim/<scenario>.mcap)")
    parser.add_argument("-o", "--output-dir", type=Path,
                        help="folder for the PNGs (default: <run>_figures beside each log)")


def run(args: argparse.Namespace) -> int:
    from pinstt.errors import ArtifactError, OutputError
    from pinstt.files.artifacts import check_meta
    from pinstt.files.outputs import OutputSet
    from pinstt.sim.mcap_log import read_metadata
    from pinstt.sim.plot import FIGURES, plot_run

    if args.output_dir is not None and args.output_dir.exists() and not args.output_dir.is_dir():
        raise OutputError(f"{args.output_dir}: is a file; -o names the folder the PNGs go in")
    for mcap in args.runs:
        try:
            meta = read_metadata(mcap)
        except ArtifactError:
            raise
        except Exception:  # noqa: BLE001 - corrupt file: plot_run reports it clearly
            meta = {}
        if isinstance(meta, dict) and "format_version" in meta:  # refuse an unknown format
            check_meta(meta, "log", mcap)
        out = args.output_dir or mcap.with_name(mcap.stem + "_figures")
        if out.exists() and not out.is_dir():
            raise OutputError(f"{out}: is a file, not the folder for {mcap}'s figures; move it "
                              "or pass -o FOLDER")
        figures = {name: out / f"{mcap.stem}_{name}.png" for name in FIGURES}
        with OutputSet(figures, inputs={"log": mcap}):  # none lands when one fails
            pngs = plot_run(mcap, out)
        for png in pngs:
            print(png)
    return 0
