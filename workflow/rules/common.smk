# Helpers shared by the rules: the case list, scenario names, format versions.

import yaml
from pathlib import Path

from pinstt.artifacts import FORMAT_VERSIONS


def case_settings(case):
    """The case's settings file (specs/<case>.yaml) as a dict."""
    path = Path("specs") / f"{case}.yaml"
    return yaml.safe_load(path.read_text()) if path.exists() else {}


def scenarios(case):
    """Scenario names of a case (nominal when the file names none)."""
    return list((case_settings(case).get("scenarios") or {"nominal": {}}).keys())


def all_targets():
    """verified.onnx, every scenario's log and its figures, for every configured case."""
    out = []
    for case in config["cases"]:
        out.append(f"artifacts/{case}/verified.onnx")
        for scenario in scenarios(case):
            out.append(f"artifacts/{case}/sim/{scenario}.mcap")
            out.append(f"artifacts/{case}/figures/{scenario}")
    return out


wildcard_constraints:
    case="[A-Za-z0-9_.-]+",
    scenario="[A-Za-z0-9_.-]+",
