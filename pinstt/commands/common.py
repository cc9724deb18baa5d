"""Argument and loading helpers shared by the stage commands."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from pinstt.artifacts import input_hash, sha256_file
from pinstt.config import CaseConfig, load_case
from pinstt.errors import ArtifactError
from pinstt.outputs import OutputSet
from pinstt.preflight import check_case
from pinstt.stl import ir, parse_file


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


def load_case_and_spec(path: Path) -> tuple[CaseConfig, ir.Spec]:
    """The validated case settings (all that any later stage reads) and its parsed spec."""
    case = load_case(path)
    spec = parse_file(case.spec_path)
    check_case(case, spec)
    return case, spec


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


def check_upstream(meta: dict[str, Any], path: Path, inputs: dict[str, Path]) -> None:
    """Refuse an upstream artifact made from different spec/case files than the current ones."""
    recorded_case = (meta.get("inputs", {}).get("case") or {}).get("path")
    current_case = inputs.get("case")
    if recorded_case and current_case is not None and Path(recorded_case).stem != \
            Path(current_case).stem and input_hash(meta, "case") != sha256_file(current_case):
        raise ArtifactError(f"{path}: was made for another case, '{Path(recorded_case).stem}' "
                            f"(from {recorded_case}), not '{Path(current_case).stem}' "
                            f"({current_case}); use this case's own artifacts")
    for name, current in inputs.items():
        recorded = input_hash(meta, name)
        if recorded is not None and recorded != sha256_file(current):
            raise ArtifactError(f"{path}: was made from a different {name} ({current} changed "
                                f"since); rebuild it (e.g. rerun snakemake)")
