"""The docs' figures and their manifest (docs/figures/manifest.json) agree: every PNG is the one
the manifest was written with, drawn from a recorded tube at a clean commit, and shown in the
docs. Whether the numbers still match the tubes this commit builds is checked by
tests/test_shipped_cases.py (``benchmarks/figures.py --check`` on every freshly built case)."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"


def _figures_script():
    """benchmarks/figures.py as a module."""
    spec = importlib.util.spec_from_file_location("figures", ROOT / "benchmarks" / "figures.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def manifest() -> dict:
    return json.loads((FIGURES / "manifest.json").read_text())


def test_every_figure_is_in_the_manifest_with_its_hash(manifest):
    shipped = sorted(p.name for p in FIGURES.glob("*.png"))
    assert sorted(manifest["figures"]) == shipped
    for name, fig in manifest["figures"].items():
        digest = hashlib.sha256((FIGURES / name).read_bytes()).hexdigest()
        assert digest == fig["sha256"], f"{name} was changed after the manifest was written"


def test_every_figure_was_drawn_from_a_recorded_tube_at_a_clean_commit(manifest):
    for name, fig in manifest["figures"].items():
        assert (ROOT / "specs" / f"{fig['case']}.yaml").is_file(), name
        assert f"artifacts/{fig['case']}/verified.onnx" in fig["inputs"], name
        assert fig["numbers"], name
        assert re.fullmatch(r"[0-9a-f]{7,40}", fig["commit"]), f"{name}: {fig['commit']}"


def test_the_docs_show_every_figure_and_only_those(manifest):
    text = "\n".join(p.read_text() for p in (ROOT / "docs").glob("*.md"))
    shown = set(re.findall(r"\(figures/([\w.-]+\.png)\)", text))
    assert shown == set(manifest["figures"])


def test_a_number_beyond_the_tolerance_is_a_difference():
    figures = _figures_script()
    tol = figures.TOLERANCE
    recorded = {"min_margin": 0.1, "max_input_ratio": 0.5}
    assert figures.differences(recorded, {"min_margin": 0.101, "max_input_ratio": 0.51}, tol) == []
    moved = figures.differences(recorded, {"min_margin": 0.2, "max_input_ratio": 0.5}, tol)
    assert moved == ["min_margin: recorded 0.1, now 0.2"]
    assert figures.differences(recorded, {"min_margin": 0.1}, tol) == [
        "max_input_ratio: recorded 0.5, now None"]
