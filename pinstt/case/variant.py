"""A case derived from another by overriding settings: a new settings file and a copy of its spec.

Sweeps make each variant this way (pinstt/pipeline/sweep.py), so that every stage reads one plain
settings file whose sha256 is the variant's provenance; a person can do the same by hand with
``pinstt derive --case specs/quadrotor.yaml --set tube.L_c=0.8 -o mine/quadrotor-lc08.yaml``.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from pinstt.case.config import CaseConfig, load_case
from pinstt.errors import ConfigError
from pinstt.files.outputs import OutputSet, atomic_path
from pinstt.files.settings import parse_yaml, read_yaml


def parse_assignment(text: str) -> tuple[list[str], Any]:
    """``a.b.c=VALUE`` -> (["a", "b", "c"], VALUE parsed as YAML, e.g. 0.8, [1, 2], {k: v})."""
    key, sep, value = text.partition("=")
    keys = key.strip().split(".")
    if not sep or not all(keys):
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE with a dotted key, e.g. "
                          f"tube.L_c=0.8")
    return keys, parse_yaml(value, f"--set {text[:80]!r}")  # aliases capped as in a file


def apply_assignments(raw: dict[str, Any], assignments: list[str]) -> dict[str, Any]:
    """A copy of ``raw`` with each ``KEY=VALUE`` set (creating the mappings on the way)."""
    out = copy.deepcopy(raw)
    for text in assignments:
        keys, value = parse_assignment(text)
        node = out
        for depth, key in enumerate(keys[:-1]):
            child = node.setdefault(key, {})
            if not isinstance(child, dict):
                raise ConfigError(f"--set {text!r}: '{'.'.join(keys[:depth + 1])}' is not a "
                                  f"mapping in the base settings")
            node = child
        node[keys[-1]] = value
    return out


def derive_case(base: Path, assignments: list[str], output: Path) -> CaseConfig:
    """Write ``output`` (base settings + assignments) and its spec copied beside it as
    ``<output stem>.stl``; both are validated as a case before anything is written."""
    source = load_case(base)  # the base itself must be valid, and names its spec
    spec_copy = output.with_suffix(".stl")
    outputs = OutputSet({"settings": output, "spec copy": spec_copy},
                        inputs={"base settings": base, "base spec": source.spec_path})
    raw = read_yaml(base)
    data = apply_assignments(raw, assignments)
    data["spec"] = spec_copy.name
    header = (f"# derived from {base} by pinstt derive"
              + "".join(f"\n#   --set {a}" for a in assignments) + "\n")
    text = header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    from pinstt.errors import SpecError
    from pinstt.files.inputs import TEXT_LIMIT, read_input

    spec_text = read_input(source.spec_path, "spec file", limit=TEXT_LIMIT, error=SpecError)
    with outputs:
        with atomic_path(spec_copy) as tmp:
            tmp.write_bytes(spec_text)
        with atomic_path(output) as tmp:
            tmp.write_text(text)
    try:
        return load_case(output)
    except ConfigError:  # an assignment made the settings invalid: leave nothing behind
        output.unlink(missing_ok=True)
        spec_copy.unlink(missing_ok=True)
        raise
