"""Property: any mutation of a valid settings file is either accepted or cleanly refused.

`pinstt sample` (in-process) on the quadrotor settings with one key dropped, or set to NaN,
an infinity, a huge, negative or zero number, a value of the wrong type, or with a section
given twice: exit 0 with a collocation written, or exit 2 naming the file, with nothing
written. Non-finite and huge numbers are always refused.
"""

from __future__ import annotations

import copy
import shutil
import tempfile
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinstt.commands.cli import main

ROOT = Path(__file__).resolve().parents[1]
VALID = yaml.safe_load((ROOT / "specs" / "quadrotor.yaml").read_text())


def leaves(value: Any, path: tuple = ()) -> list[tuple]:
    """Key paths of every leaf and every mapping/list in the document (the root excluded)."""
    out = [path] if path else []
    if isinstance(value, dict):
        for key, item in value.items():
            out += leaves(item, path + (key,))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out += leaves(item, path + (i,))
    return out


PATHS = [p for p in leaves(VALID) if p[0] != "spec"]
ALWAYS_REFUSED = {"nan": float("nan"), "inf": float("inf"), "-inf": float("-inf"),
                  "huge": 1e300, "huge int": 2**70}
OTHER = {"negative": -1.5, "zero": 0, "minus one": -1, "large": 1e9, "text": "fast",
         "list": [1, "a"], "mapping": {"x": 1}, "null": None, "true": True, "one": 1}


def mutate(doc: dict, path: tuple, action: str) -> dict:
    """``doc`` with the value at ``path`` dropped or replaced by the value of ``action``."""
    doc = copy.deepcopy(doc)
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    if action == "drop":
        del parent[path[-1]]
    else:
        parent[path[-1]] = {**ALWAYS_REFUSED, **OTHER}[action]
    return doc


def run_sample(text: str, folder: Path) -> tuple[int, str, Path, Path]:
    """``pinstt sample`` on settings ``text`` in ``folder``: exit code, stderr, paths."""
    import contextlib
    import io

    case = folder / "quadrotor.yaml"
    case.write_text(text)
    out = folder / "out" / "collocation.npz"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["sample", "--case", str(case), "-o", str(out)])
    return code, err.getvalue(), case, out


def check(code: int, err: str, case: Path, out: Path) -> None:
    """Accepted with the collocation written, or refused (2) naming the file, nothing written."""
    assert "Traceback" not in err
    if code == 0:
        assert out.is_file()
    else:
        assert code == 2, err
        assert str(case) in err, err
        assert not out.parent.exists()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(PATHS),
       action=st.sampled_from(["drop", *ALWAYS_REFUSED, *OTHER]),
       duplicate=st.sampled_from([None, "system", "tube", "controller", "scenarios"]))
def test_mutated_settings_are_accepted_or_refused_cleanly(path: tuple, action: str,
                                                          duplicate: str | None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        shutil.copy(ROOT / "specs" / "quadrotor.stl", folder / "quadrotor.stl")
        doc = mutate(VALID, path, action)
        text = yaml.safe_dump(doc, sort_keys=False)
        if duplicate is not None and duplicate in doc:
            text += yaml.safe_dump({duplicate: VALID[duplicate]}, sort_keys=False)
        code, err, case, out = run_sample(text, folder)
        check(code, err, case, out)
        if duplicate is not None and duplicate in doc:
            assert code == 2 and f"duplicate key '{duplicate}'" in err
        elif action in ALWAYS_REFUSED:
            assert code == 2, f"{action} at {'.'.join(map(str, path))} was accepted"


def test_the_unmutated_settings_and_a_harmless_drop_are_accepted(tmp_path: Path) -> None:
    shutil.copy(ROOT / "specs" / "quadrotor.stl", tmp_path / "quadrotor.stl")
    for doc in (VALID, mutate(VALID, ("description",), "drop")):
        code, err, case, out = run_sample(yaml.safe_dump(doc, sort_keys=False), tmp_path)
        assert code == 0, err
        check(code, err, case, out)
        shutil.rmtree(out.parent)
