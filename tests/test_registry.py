"""Robots are plug-ins (pinstt.case.robots): every declaration resolves, and no generic
module compares a model name."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from pinstt.errors import ConfigError
from pinstt.case.robots import ROBOTS, load, robot

PACKAGE = Path(__file__).resolve().parents[1] / "pinstt"


def _own_modules() -> set[Path]:
    """The registry and every module a declaration names (a robot's plant and proof)."""
    own = {PACKAGE / "case" / "robots.py"}
    for r in ROBOTS.values():
        for path in (r.plant, r.proof, r.start_fraction):
            if isinstance(path, str):
                own.add(PACKAGE.parent / (path.partition(":")[0].replace(".", "/") + ".py"))
    return own


@pytest.mark.parametrize("model", sorted(ROBOTS))
def test_every_declaration_resolves(model: str) -> None:
    declared = robot(model)
    assert callable(load(declared.plant).from_config)
    if declared.proof is not None:
        assert callable(load(declared.proof))
    if isinstance(declared.start_fraction, str):
        assert callable(load(declared.start_fraction))
    assert declared.point_mass or declared.proof is not None  # an arm brings its own proof


def test_an_unknown_model_names_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="known: double_integrator, franka"):
        robot("unicycle")


def model_comparisons(source: str) -> list[int]:
    """Lines of ``source`` that compare something with a registered model name."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            for part in [node.left, *node.comparators]:
                consts = part.elts if isinstance(part, (ast.Tuple, ast.List, ast.Set)) else [part]
                if any(isinstance(c, ast.Constant) and c.value in ROBOTS for c in consts):
                    lines.append(node.lineno)
    return lines


def test_no_generic_module_compares_a_model_name() -> None:
    """``model == "franka"`` (or ``!=``, ``in``) appears only in a robot's own modules."""
    own = _own_modules()
    found = [f"{path.relative_to(PACKAGE.parent)}:{line}" for path in PACKAGE.rglob("*.py")
             if path not in own for line in model_comparisons(path.read_text())]
    assert found == []


def test_the_scan_sees_a_comparison() -> None:
    assert model_comparisons('if case.system["model"] == "franka":\n    pass\n') == [1]
    assert model_comparisons('ok = model in ("double_integrator", "x")\n') == [1]
    assert model_comparisons('d = {"model": "franka"}\n') == []
