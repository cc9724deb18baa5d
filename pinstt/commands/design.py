"""`pinstt design`: the tracking proof's budget for a case, before training (docs/tracking-proof.md).

Prints, per axis, the funnel, the drift budget the input limit leaves at the control step, the
radius a tube at its full rates needs, and the velocity it needs; exits 4 when no tube can be
tracked provably under the declared limits, naming the limit and by how much.
"""

from __future__ import annotations

import argparse
import json

from pinstt.commands.common import add_case_argument, load_case_and_spec
from pinstt.errors import CertificateError, ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the design as JSON")


def run(args: argparse.Namespace) -> int:
    from pinstt.control.design import design, format_design
    from pinstt.control.tracking import tracking_setup

    case, spec = load_case_and_spec(args.case)
    if case.system["model"] == "franka":
        raise ConfigError(f"{case.path}: the design step covers the point-mass models; the arm's "
                          "tracking is not proven by this pinstt (docs/tracking-proof.md)")
    setup = tracking_setup(case, spec)
    if setup.law != "feedforward":
        raise ConfigError(f"{case.path}: key 'controller.law' is {setup.law!r}; the design step "
                          "sizes the feedforward law (the paper's law is rarely provable)")
    d = design(setup, float(case.tube["L_c"]), float(case.tube["L_r"]),
               float(case.tube["r_min"]))
    print(json.dumps(d, indent=2) if args.json else format_design(d, spec.layout.names()))
    if not d["possible"]:
        raise CertificateError(f"{case.path}: tracking cannot be proven for any tube under these "
                               f"limits: {'; '.join(d['problems'])}")
    return 0
