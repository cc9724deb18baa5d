"""Argument and loading helpers shared by the stage commands."""

from __future__ import annotations

import argparse
from pathlib import Path

from pinstt.case.config import CaseConfig
from pinstt.files.outputs import OutputSet


def add_case_argument(parser: argparse.ArgumentParser) -> None:
    """``--case specs/<case>.yaml`` (the spec is the .stl it names, by default beside it)."""
    parser.add_argument("--case", required=True, type=Path, metavar="YAML",
                        help="case settings file, e.g. specs/quadrotor.yaml")


def add_output_argument(parser: argparse.ArgumentParser, what: str, default: str) -> None:
    """``-o/--output``, optional: by default the workflow's path, ``default`` with ``<case>``
    standing for the settings file's name (``specs/door.yaml``: ``artifacts/door/...``)."""
    parser.add_argument("-o", "--output", type=Path,
                        help=f"{what} (default: {default}, where the workflow puts it)")


def conventional_output(args: argparse.Namespace, default: str) -> Path:
    """``args.output``, or the workflow's path for the case of ``args.case``."""
    if args.output is not None:
        return args.output
    return Path(default.replace("<case>", Path(args.case).stem))



def stage_outputs(outputs: dict[str, Path | None], inputs: dict[str, Path | None],
                  need: dict[str, int] | None = None) -> OutputSet:
    """This run's outputs, refused now, before the work, when one cannot be written (folder
    read-only or full, a device or folder at the path) or names one of ``inputs`` or another
    output; written inside ``with`` they land together."""
    return OutputSet(outputs, inputs=inputs, need=need)


def case_files(case: CaseConfig) -> dict[str, Path]:
    """The case's own files, as inputs an output must never replace."""
    return {"case settings": case.path, "spec": case.spec_path}


def case_inputs(case: CaseConfig) -> dict[str, Path]:
    """Provenance inputs every stage records: the spec text and the case settings."""
    return {"spec": case.spec_path, "case": case.path}


def write_stage_log(path: Path, meta: dict, topic: str, messages: list[dict]) -> None:
    """A small MCAP log of a stage run (what it made, from what), beside its artifact."""
    from pinstt.sim.mcap_log import McapLog

    with McapLog(path, metadata=meta) as log:
        for i, message in enumerate(messages):
            log.write(topic, float(i), message)
