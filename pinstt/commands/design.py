"""`pinstt design`: the tracking proof's budget for a case, before training (docs/tracking-proof.md).

Prints every value training and the proofs will use that the settings may leave out (L_c, L_r,
the grid, the network, training's epochs, the funnel), each marked stated or derived; the
speed the task needs where the formula shows it (:mod:`pinstt.stl.speed_need`) against L_c;
then, per axis, the funnel, the drift budget the input limit leaves at the control step, the
radius a tube at its full rates needs, and the velocity it needs. Exits 4 when no tube can be
tracked provably under the declared limits, naming the limit and by how much.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from pinstt.case.robots import robot
from pinstt.commands.common import add_case_argument
from pinstt.errors import CertificateError, ConfigError
from pinstt.pipeline.preflight import load_case_and_spec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    parser.add_argument("--json", action="store_true", help="print the design as JSON")


#: the settings filled in on load when a case leaves them out (pinstt.case.defaults,
#: pinstt.case.config)
DERIVED_KEYS = (("tube", "L_c", "m/s", "the centre's speed bound"),
                ("tube", "L_r", "m/s", "the radius' rate bound"),
                ("tube", "grid_spacing", "s", "the verifier's time grid"),
                ("tube", "width", "", "network width"),
                ("tube", "depth", "", "network depth"),
                ("training", "max_epochs", "", "training's epoch budget"),
                ("training", "patience", "", "epochs without progress before it stops"),
                ("controller", "p_v", "m/s", "the funnel's initial width"),
                ("controller", "q_v", "m/s", "the funnel's final width"),
                ("controller", "mu_v", "1/s", "the funnel's decay rate"))


def derived_values(case: Any) -> list[dict[str, Any]]:
    """Each of DERIVED_KEYS with its value in use and whether the settings file states it."""
    from pinstt.files.settings import read_yaml

    raw = read_yaml(case.path)
    rows = []
    for section, key, unit, what in DERIVED_KEYS:
        value = case.data.get(section, {}).get(key)
        if value is None:
            continue
        stated = isinstance(raw, dict) and key in (raw.get(section) or {})
        rows.append({"key": f"{section}.{key}", "value": value, "unit": unit, "what": what,
                     "source": "stated" if stated else "derived"})
    return rows


def format_values(rows: list[dict[str, Any]], case: Any, needs: list[Any]) -> str:
    """The values in use and the speed the task needs, as lines a person reads."""
    lines = ["values in use (derived: filled in from the limits and the formula):"]
    for row in rows:
        unit = f" {row['unit']}" if row["unit"] else ""
        lines.append(f"  {row['key']:<22} {str(row['value']):>12}{unit:<5} {row['source']:<8} "
                     f"{row['what']}")
    tube = case.tube
    inflation = (float(tube["L_c"]) + float(tube["L_r"])) * float(tube["grid_spacing"]) / 2
    lines.append(f"  the verifier inflates every ball by (L_c + L_r)·grid_spacing/2 = "
                 f"{inflation:.4g} m")
    keep = (1.0 - float(tube["rate_margin"])) * float(tube["L_c"])
    if not needs:
        lines.append("speed the task needs: no bound from the formula (no region to reach from "
                     "x0 or between two forced visits)")
    for need in needs[:5]:
        verdict = ("within" if need.speed <= keep else "MORE than")
        lines.append(f"speed the task needs: {need.describe()}: {verdict} what training lets the "
                     f"centre move, (1 - rate_margin)·L_c = {keep:.3g} m/s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from pinstt.certify.design import design, format_design
    from pinstt.certify.tracking import tracking_setup

    from pinstt.certify.task import initial_state
    from pinstt.stl.speed_need import speed_needs

    case, spec = load_case_and_spec(args.case)
    rows = derived_values(case)
    point_mass = robot(case.system["model"]).point_mass
    needs = speed_needs(spec, initial_state(spec, case)) if point_mass else []
    if not args.json:
        print(format_values(rows, case, needs))
    if not point_mass:
        raise ConfigError(f"{case.path}: the design step covers the point-mass models; an arm's "
                          "tracking is proven by 'pinstt verify' from its own model "
                          "(docs/tracking-proof.md)")
    setup = tracking_setup(case, spec)
    if setup.law != "feedforward":
        raise ConfigError(f"{case.path}: key 'controller.law' is {setup.law!r}; the design step "
                          "sizes the feedforward law (the paper's law is rarely provable)")
    d = design(setup, float(case.tube["L_c"]), float(case.tube["L_r"]),
               float(case.tube["r_min"]))
    d["values"] = rows
    d["speed_needs"] = [{"what": n.what, "distance": n.distance * n.trips, "seconds": n.seconds,
                         "speed": n.speed} for n in needs]
    print(json.dumps(d, indent=2) if args.json else format_design(d, spec.layout.names()))
    if not d["possible"]:
        raise CertificateError(f"{case.path}: tracking cannot be proven for any tube under these "
                               f"limits: {'; '.join(d['problems'])}")
    return 0
