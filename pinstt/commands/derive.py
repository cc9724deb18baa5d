"""`pinstt derive`: a case derived from another with settings overridden (used by sweeps)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pinstt.commands.common import add_case_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `pinstt derive`."""
    add_case_argument(parser)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        dest="assignments",
                        help="a setting to override, dotted key and YAML value, e.g. "
                             "tube.L_c=0.8 or 'scenarios.mc-0={disturbance: random, seed: 3}' "
                             "(repeatable)")
    parser.add_argument("-o", "--output", required=True, type=Path,
                        help="settings file to write; the spec is copied beside it as .stl")


def run(args: argparse.Namespace) -> int:
    """Write the derived settings and the spec copy, both validated as a case."""
    from pinstt.case.variant import derive_case

    case = derive_case(args.case, args.assignments, args.output)
    print(f"{args.output}: case '{case.name}' from {args.case} "
          f"({len(args.assignments)} setting(s) overridden; spec {case.spec_path})")
    return 0
