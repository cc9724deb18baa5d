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


def test_a_lazy_upward_import_breaks_the_floors(tmp_path: Path) -> None:
    root = copy_with(tmp_path, "pinstt/stl/ir.py",
                     "def _upward():\n    from pinstt.commands import cli  # noqa: F401\n")
    result = lint(root)
    assert result.returncode != 0
    assert "floors: a package imports only from the floors below it BROKEN" in result.stdout
    assert "pinstt.stl.ir -> pinstt.commands.cli" in result.stdout


def test_a_type_checking_import_counts(tmp_path: Path) -> None:
    root = copy_with(tmp_path, "pinstt/certify/bounds.py",
                     "from typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n"
                     "    from pinstt.tube.network import TubeNet  # noqa: F401\n")
    result = lint(root)
    assert result.returncode != 0
    assert "the certifier imports no training code (pinstt.tube)" in result.stdout
    assert "pinstt.certify.bounds -> pinstt.tube.network" in result.stdout


def test_the_certifier_may_not_import_torch(tmp_path: Path) -> None:
    root = copy_with(tmp_path, "pinstt/certify/psi.py",
                     "def _torch():\n    import torch  # noqa: F401\n")
    result = lint(root)
    assert result.returncode != 0
    assert "no module of the certifier imports torch BROKEN" in result.stdout


def test_a_circle_inside_one_floor_is_refused(tmp_path: Path) -> None:
    # psi is below tracking (tracking imports it); the way back closes a circle in pinstt.certify
    root = copy_with(tmp_path, "pinstt/certify/psi.py",
                     "def _back():\n    from pinstt.certify import tracking  # noqa: F401\n")
    result = lint(root)
    assert result.returncode != 0
    assert "floors: a package imports only from the floors below it KEPT" in result.stdout
    assert "No cycles are allowed in pinstt.certify" in result.stdout


def test_a_circle_between_packages_is_refused(tmp_path: Path) -> None:
    # sim imports systems; an import back is upward and closes a circle of two packages
    root = copy_with(tmp_path, "pinstt/systems/disturbance.py",
                     "def _back():\n    from pinstt.sim import scenario  # noqa: F401\n")
    result = lint(root)
    assert result.returncode != 0
    assert "floors: a package imports only from the floors below it BROKEN" in result.stdout
    assert "No cycles are allowed in pinstt." in result.stdout
