"""The shell sessions quoted in README.md and docs/ are run, and their output is compared.

Every quoted ``$ command`` runs in one scratch copy of the workflow (README first, then the
docs in name order), so a later block may read what an earlier one built; a command quoted
twice (after the same exit status) runs once. Then each file's ``python`` blocks run there as
one script (a later block may use an earlier one's names). docs/benchmarks.md is left out: its
tables are dated measurements, each with the command that made it."""

from __future__ import annotations

import difflib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from _doc_blocks import Session, matches, normalise, python_blocks, sessions

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md"] + sorted(p for p in (ROOT / "docs").glob("*.md")
                                     if p.name != "benchmarks.md")
#: what the sessions may use: the workflow, the shipped cases and the examples
COPIED = ["workflow", "config", "specs", "examples"]


def _all_sessions() -> list[Session]:
    return [s for path in DOCS for s in sessions(path)]


def test_the_readme_and_tutorial_quote_sessions():
    """The user's first screens show real output (so the test below has something to check)."""
    names = {s.path.name for s in _all_sessions()}
    assert {"README.md", "tutorial.md"} <= names


def test_a_changed_table_fails_and_a_new_measurement_does_not():
    """The comparison ignores re-measured numbers but not a table's layout or counts."""
    shown = ["part      check                  required       proven       margin  result",
             "tube      speed                      0.67       0.6508      +0.0192  ok",
             "artifacts/door/certificate.json: tube certified (all 7 tube checks passed)"]
    remeasured = [shown[0], "tube      speed                      0.67        0.612     +0.058  ok",
                  shown[2]]
    assert matches(shown, remeasured)
    assert not matches(shown, [shown[0].replace("margin", "slack"), *remeasured[1:]])
    assert not matches(shown, [shown[0], remeasured[1], shown[2].replace("7", "6")])
    assert not matches(shown, remeasured[:2])
    assert matches(["a", "...", "c"], ["a", "b", "b", "c"])
    assert normalise("trained in 57 epochs (1.66 s)") == "trained in N epochs (N s)"


def _run(command: str, cwd: Path, last_rc: int) -> tuple[int, list[str]]:
    """Run one quoted command with bash in ``cwd`` (``$?`` is the previous command's status)."""
    env = dict(os.environ, OMP_NUM_THREADS="1",
               PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ["PATH"]]))
    done = subprocess.run(["bash", "-c", f"(exit {last_rc}); {command}"], cwd=cwd, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          timeout=900)
    return done.returncode, done.stdout.splitlines()


@pytest.mark.slow
def test_every_quoted_session_prints_what_the_docs_show(tmp_path):
    """Each quoted command's output fits what the docs show (numbers aside)."""
    for name in COPIED:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, tmp_path / name)
        else:
            shutil.copy(source, tmp_path / name)
    ran: dict[tuple[str, int], tuple[int, list[str]]] = {}
    failures: list[str] = []
    for session in _all_sessions():
        rc = 0
        for command in session.commands:
            key = (command.text, rc)
            if key not in ran:
                ran[key] = _run(command.text, tmp_path, rc)
            rc, output = ran[key]
            if not matches(command.expected, output):
                diff = "\n".join(difflib.unified_diff(
                    command.expected, output, "documented", "printed", lineterm=""))
                failures.append(f"{session.where}: $ {command.text}\n{diff}")
    for path in DOCS:
        blocks = python_blocks(path)
        if not blocks:
            continue
        script = "\n".join(f"# {path.name}:{line}\n{code}" for line, code in blocks)
        done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              timeout=300, env=dict(os.environ, OMP_NUM_THREADS="1"))
        if done.returncode:
            failures.append(f"{path.name}: its python blocks failed:\n{done.stdout[-3000:]}")
    assert not failures, "\n\n".join(failures)
