"""Shared fixtures: paths of the shipped specs, small case settings written to tmp dirs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"


@pytest.fixture
def case_copy(tmp_path: Path):  # noqa: ANN201 - returns a factory
    """Copy ``specs/<name>.stl`` and ``.yaml`` into tmp_path; optional YAML text replaces it."""

    def make(name: str, yaml_text: str | None = None, stl_text: str | None = None) -> Path:
        stl = tmp_path / f"{name}.stl"
        yml = tmp_path / f"{name}.yaml"
        if stl_text is None:
            shutil.copy(SPECS / f"{name}.stl", stl)
        else:
            stl.write_text(stl_text)
        if yaml_text is None:
            shutil.copy(SPECS / f"{name}.yaml", yml)
        else:
            yml.write_text(yaml_text)
        return yml

    return make
