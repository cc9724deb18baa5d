"""The floors of docs/architecture.md: a package imports only from the floors below it, the
certifier imports no training code, and no import goes round in a circle (import-linter
contracts in pyproject.toml; every import counts, inside functions and under TYPE_CHECKING)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("importlinter")

ROOT = Path(__file__).resolve().parents[1]


def lint(root: Path) -> subprocess.CompletedProcess:
    """Run the contracts of ``root``/pyproject.toml on the ``pinstt`` package in ``root``."""
    env = {**os.environ, "PYTHONPATH": str(root), "NO_COLOR": "1", "COLUMNS": "200"}
    code = ("import sys; from importlinter.cli import lint_imports; "
            "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, "
            "no_logo=True))")
    return subprocess.run([sys.executable, "-c", code], cwd=root, env=env,
                          capture_output=True, text=True, timeout=120)


def copy_with(tmp_path: Path, module: str, code: str) -> Path:
    """A copy of pinstt and its contracts with ``code`` appended to ``module`` (a path)."""
    shutil.copytree(ROOT / "pinstt", tmp_path / "pinstt",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    target = tmp_path / module
    target.write_text(target.read_text() + "\n\n" + code)
    return tmp_path


def test_the_package_keeps_every_contract() -> None:
    result = lint(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout


FLOORS = "floors: a package imports only from the floors below it"
NO_TRAINING = ("the certifier imports no training code (pinstt.tube), not even through another "
               "module BROKEN")
NO_TORCH = "no module of the certifier imports torch BROKEN"
BROKEN = [
    # a lazy import counts: the language floor reaching up to the command line
    ("pinstt/stl/ir.py", "def _upward():\n    from pinstt.commands import cli  # noqa: F401\n",
     [f"{FLOORS} BROKEN", "pinstt.stl.ir -> pinstt.commands.cli"]),
    # so does a type-only one: the certifier naming the trainer's network
    ("pinstt/certify/bounds.py", "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n"
     "    from pinstt.tube.network import TubeNet  # noqa: F401\n",
     [NO_TRAINING, "pinstt.certify.bounds -> pinstt.tube.network"]),
    ("pinstt/certify/psi.py", "def _torch():\n    import torch  # noqa: F401\n", [NO_TORCH]),
    # psi is below tracking (tracking imports it): the way back closes a circle in one package
    ("pinstt/certify/psi.py",
     "def _back():\n    from pinstt.certify import tracking  # noqa: F401\n",
     [f"{FLOORS} KEPT", "No cycles are allowed in pinstt.certify"]),
    # sim imports systems: an import back is upward and closes a circle of two packages
    ("pinstt/systems/disturbance.py",
     "def _back():\n    from pinstt.sim import scenario  # noqa: F401\n",
     [f"{FLOORS} BROKEN", "No cycles are allowed in pinstt."]),
]


@pytest.mark.parametrize(("module", "code", "said"), BROKEN,
                         ids=["lazy-upward", "type-checking", "torch", "circle-in-package",
                              "circle-between-packages"])
def test_an_injected_import_breaks_its_contract(tmp_path: Path, module: str, code: str,
                                                said: list[str]) -> None:
    result = lint(copy_with(tmp_path, module, code))
    assert result.returncode != 0
    for text in said:
        assert text in result.stdout, result.stdout
