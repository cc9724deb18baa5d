"""Every shipped case builds certified from nothing, as a user builds it, with the verdicts the
shipped-cases table of docs/benchmarks.md states, and the docs' figures still show its tubes.

A fresh copy of the workflow (workflow/, config/, specs/) with no artifacts runs
``snakemake --cores 2 artifacts/<case>/verified.onnx`` for every case of specs/ (a few minutes
on 2 cores); then each certificate must have its tube part certified and the tracking verdict
of that table (PROVEN, or not proven for the arm), and ``pinstt verify`` must agree; and
``benchmarks/figures.py --check`` recomputes the numbers of every docs figure from these fresh
tubes and compares them with docs/figures/manifest.json; and each case's compiled C
controller drives every covered scenario without leaving its tube.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from test_ccode import _c_law_covers as c_law_covers
from test_workflow import ROOT, fresh_copy, pinstt, snakemake

pytestmark = pytest.mark.slow


def shipped_cases() -> list[str]:
    """Every case of specs/: a settings file with its spec beside it."""
    return sorted(p.stem for p in (ROOT / "specs").glob("*.yaml")
                  if (ROOT / "specs" / f"{p.stem}.stl").exists())


def documented_verdicts(page: str = "docs/benchmarks.md",
                        heading: str = "## Results of the shipped cases") -> dict[str, bool]:
    """{case: tracking proven} from a shipped-cases table: docs/benchmarks.md's results, or the
    README's "Shipped cases" (a row may name several cases, "stlcg-1, stlcg-2")."""
    text = (ROOT / page).read_text()
    section = text.split(heading, 1)[1].split("\n## ", 1)[0]
    # a cell may hold an escaped pipe (\\|dv_r/dt\\|): not a column boundary
    header, *rows = [line.replace("\\|", "¦") for line in section.splitlines()
                     if line.startswith("| ")]
    columns = [c.strip() for c in header.strip("|").split("|")]
    case, tracking = columns.index("case"), columns.index("tracking")
    verdicts = {}
    for line in rows:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == len(columns):
            for name in cells[case].split(","):
                verdicts[name.strip()] = cells[tracking].startswith("PROVEN")
    return verdicts


def readme_verdicts() -> dict[str, bool]:
    """{case: tracking proven} from the README's "Shipped cases" table."""
    return documented_verdicts("README.md", "## Shipped cases")


def test_the_results_table_lists_every_shipped_case() -> None:
    assert set(documented_verdicts()) == set(shipped_cases())
    assert documented_verdicts()["franka"] is False  # the arm's tracking is not proven
    assert documented_verdicts()["two-link"] is True  # the two-link arm's is (docs/two-link.md)
    assert readme_verdicts() == documented_verdicts()  # the README's table says the same


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh copy in which every shipped case's verified.onnx was built from nothing."""
    workdir = fresh_copy(tmp_path_factory.mktemp("shipped") / "checkout")
    assert not (workdir / "artifacts").exists()
    run = snakemake(workdir, "--keep-going",
                    *[f"artifacts/{case}/verified.onnx" for case in shipped_cases()],
                    timeout=1500)
    failed = re.findall(r"Error in rule (\w+):\n.*?wildcards: case=(\S+)", run.stdout, re.S)
    assert run.returncode == 0, (f"failed: {failed}\n" + run.stdout[-6000:])
    return workdir


@pytest.mark.parametrize("case", shipped_cases())
def test_shipped_case_is_certified_with_the_documented_verdict(built: Path, case: str) -> None:
    art = built / "artifacts" / case
    assert (art / "verified.onnx").is_file()
    cert = json.loads((art / "certificate.json").read_text())
    tube = [c for c in cert["checks"] if c["part"] == "tube"]
    assert tube and all(c["passed"] for c in tube), [c["name"] for c in tube if not c["passed"]]
    proven = bool((cert.get("tracking") or {}).get("proven"))
    assert proven is documented_verdicts()[case], f"{case}: tracking proven = {proven}"
    # an independent re-check in the same copy agrees (exit 0; --require-tracking where proven)
    again = pinstt(built, "verify", "--case", f"specs/{case}.yaml", "--tube",
                   f"artifacts/{case}/tube.npz", "-o", f"artifacts/{case}/again.json", "--quiet",
                   *(["--require-tracking"] if proven else []))
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]


def test_the_docs_figures_match_the_freshly_built_tubes(built: Path) -> None:
    """Each docs figure's numbers, recomputed from this build, are the manifest's (within its
    tolerance): else rerun ``python benchmarks/figures.py`` and commit the figures."""
    check = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "figures.py"), "--check",
                            "--artifacts", str(built / "artifacts")], capture_output=True,
                           text=True, timeout=1800, check=False)
    assert check.returncode == 0, check.stdout[-4000:] + check.stderr[-3000:]


@pytest.mark.parametrize("case", shipped_cases())
def test_compiled_closed_loop_stays_in_its_tube_in_every_scenario(built: Path, case: str) -> None:
    """The case's C controller (export --controller) drives every covered scenario (simulate
    --controller c): no tube exit, and its input within the proven bound of Python's (every
    shipped case: the C law covers point masses and arms with a 2-D or 3-D task space)."""
    assert c_law_covers(case), case
    from pinstt.pipeline.preflight import load_case_and_spec

    a = f"artifacts/{case}"
    done = pinstt(built, "export", "--case", f"specs/{case}.yaml", "--tube", f"{a}/tube.npz",
                  "--certificate", f"{a}/certificate.json", "--controller", f"{a}/controller")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    settings, _ = load_case_and_spec(built / "specs" / f"{case}.yaml")
    for scenario in settings.scenarios:
        out = f"{a}/sim/c-{scenario}.mcap"
        run = subprocess.run([sys.executable, "-m", "pinstt.commands.cli", "simulate", "--case",
                              f"specs/{case}.yaml", "--tube", f"{a}/verified.onnx", "--scenario",
                              scenario, "--controller", "c", "-o", out, "--quiet"], cwd=built,
                             capture_output=True, text=True, timeout=1800, check=False)
        assert run.returncode == 0, (scenario, run.stdout[-3000:] + run.stderr[-3000:])
        summary = json.loads((built / out).with_suffix(".json").read_text())["summary"]
        assert summary["tube"]["exits"] == 0, (case, scenario)
        compiled = summary["compiled_controller"]
        assert compiled["within_bound"] and compiled["steps"] == summary["steps"] + 1, compiled
