"""docs/case-settings.md stays in step with the schema, the defaults and the certificate."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from pinstt.case.config import DEFAULTS, SCHEMA
from pinstt.systems.disturbance import DISTURBANCE_KEYS

ROOT = Path(__file__).resolve().parents[1]
DOC = (ROOT / "docs" / "case-settings.md").read_text()
SECTIONS = ("system", "tube", "training", "controller", "simulation", "scenarios")


def section(name: str) -> str:
    """The text of the doc's ``## `name:` ...`` section."""
    match = re.search(rf"^## `{name}:`.*?(?=^## |\Z)", DOC, re.M | re.S)
    assert match, f"docs/case-settings.md has no section for {name}:"
    return match.group(0)


def section_top() -> str:
    """The doc's ``## Top level`` section."""
    match = re.search(r"^## Top level.*?(?=^## )", DOC, re.M | re.S)
    assert match
    return match.group(0)


def rows(text: str) -> dict[str, list[str]]:
    """Table rows keyed by their first cell's backticked key: {key: [cells...]}."""
    out = {}
    for line in text.splitlines():
        match = re.match(r"\|\s*`([^`]+)`\s*\|(.*)\|\s*$", line)
        if match:
            out[match.group(1)] = [c.strip() for c in match.group(2).split("|")]
    return out


def nested_keys(schema: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted paths of every key below an object schema (array items included)."""
    out = []
    for key, sub in schema.get("properties", {}).items():
        path = f"{prefix}{key}"
        out.append(path)
        out += nested_keys(sub, f"{path}.")
        if sub.get("type") == "array" and isinstance(sub.get("items"), dict):
            out += nested_keys(sub["items"], f"{path}.")
    return out


@pytest.mark.parametrize("name", SECTIONS[:-1])
def test_every_schema_key_is_documented(name: str) -> None:
    text = section(name)
    table = rows(text)
    for path in nested_keys(SCHEMA["properties"][name]):
        parts = path.split(".")
        if len(parts) == 1:
            assert path in table or any(k.startswith(f"{path}.") for k in table), \
                f"{name}.{path} has no row in docs/case-settings.md"
        else:
            assert re.search(rf"\b{re.escape(parts[-1])}\b", text), \
                f"{name}.{path} is not mentioned in docs/case-settings.md"


def test_every_top_level_key_is_documented() -> None:
    table = rows(section_top())
    assert set(SCHEMA["properties"]) <= set(table)


def test_every_scenario_key_is_documented() -> None:
    from pinstt.systems.franka import ARM_SCENARIO_KEYS

    table = rows(section("scenarios"))
    assert DISTURBANCE_KEYS | ARM_SCENARIO_KEYS <= set(table)


def _flat_defaults() -> list[tuple[str, str, Any]]:
    out = []
    for name in ("tube", "training", "controller", "simulation"):
        for key, value in DEFAULTS[name].items():
            if isinstance(value, dict) and name == "controller":
                out += [(name, f"{key}.{k}", v) for k, v in value.items()]
            elif not isinstance(value, dict):
                out.append((name, key, value))
    return out


@pytest.mark.parametrize("name, key, value", _flat_defaults(),
                         ids=[f"{n}.{k}" for n, k, _ in _flat_defaults()])
def test_documented_defaults_match(name: str, key: str, value: Any) -> None:
    cells = rows(section(name))[key]
    default = cells[1].strip("` ")
    if isinstance(value, bool):
        assert default == str(value).lower()
    elif isinstance(value, str):
        assert default == value
    else:
        assert float(default) == pytest.approx(value), f"{name}.{key}: doc says {default}"


def test_every_certificate_check_is_explained() -> None:
    source = (ROOT / "pinstt" / "certify" / "verify.py").read_text() \
        + (ROOT / "pinstt" / "certify" / "tracking.py").read_text()
    names = set(re.findall(r'CheckResult\(\s*"([a-z0-9_]+)"', source))
    names |= set(re.findall(r'\(\s*"([a-z0-9_]+)",\s*(?:l_c|l_r|r_d),', source))
    assert {"speed", "radius_rate", "radius_min", "stl", "start", "falsification"} <= names
    match = re.search(r"^## Reading the certificate.*?(?=^## |\Z)", DOC, re.M | re.S)
    assert match
    explained = set(rows(match.group(0)))
    assert names <= explained, f"not explained: {sorted(names - explained)}"
