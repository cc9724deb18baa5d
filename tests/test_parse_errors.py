"""Malformed specs: each error names the line, column and what is wrong; `pinstt check` exits 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from pinstt.commands.cli import main
from pinstt.errors import SpecError
from pinstt.stl import parse

H = "signal x, y\nhorizon 20\nregion A = ball([0, 0], 1)\n"
AG = "agents a1, a2 : x, y\nhorizon 1\n"

#: id -> (text, line, column, message fragment)
CASES: dict[str, tuple[str, int, int, str]] = {
    # syntax
    "missing-bracket": (H + "spec F[0,5 A\n", 4, 12, "unexpected 'A'; expected '*', '+', '-', '/', ']'"),
    "bad-character": (H + "spec A $ A\n", 4, 8, "unexpected character '$'; expected '&'"),
    "unexpected-eof": (H + "spec A &\n", 4, 9, "unexpected end of file; expected '!', '('"),
    "missing-interval": (H + "spec F A\n", 4, 8, "unexpected 'A'; expected '[' ('F' is the eventually "
                                                  "operator and needs an interval"),
    "until-chain": (H + "spec A U[0,1] A U[0,1] A\n", 4, 17, "'U' does not chain; add parentheses"),
    "iff-chain": (H + "spec A <-> A <-> A\n", 4, 14, "'<->' does not chain; add parentheses"),
    "misspelled-operator": (H + "spec eventualy[0,1] A\n", 4, 15,
                            "'eventualy' is not an operator; the temporal operators are F/eventually"),
    # names
    "unknown-region": (H + "spec F[0,5] B\n", 4, 13, "unknown region 'B'; known regions: A"),
    "unknown-name": (H + "spec x >= q\n", 4, 11, "unknown name 'q'; known components: x, y"),
    "unknown-agent": (AG + "spec dist(a1, a3) >= 1\n", 3, 15, "unknown agent 'a3'; known agents: a1, a2"),
    "unknown-component": (AG + "spec a1.z >= 1\n", 3, 9, "unknown component 'z'; known components: x, y"),
    "not-an-agent": ("signal x, y\nhorizon 1\nspec dist(a1, a2) >= 1\n", 3, 11,
                     "'a1' is not an agent: this signal has a single agent"),
    "which-agent": (AG + "region A = ball([0, 0], 1)\nspec A\n", 4, 6, "which agent must be in 'A'? write 'a1 in A'"),
    "ambiguous-component": (AG + "spec x >= 1\n", 3, 6, "'x' is ambiguous with several agents; write 'a1.x'"),
    "region-as-number": (H + "spec F[0, A] A\n", 4, 11, "'A' is a region; a number is needed here"),
    "component-as-predicate": (H + "spec x\n", 4, 6, "'x' is a signal component, not a predicate"),
    # duplicates and reserved names
    "duplicate-region": (H + "region A = ball([1, 1], 1)\nspec A\n", 4, 8,
                         "duplicate name 'A': already declared as a region"),
    "duplicate-component": ("signal x, x\nhorizon 1\nspec true\n", 1, 11,
                            "duplicate name 'x' in the signal declaration"),
    "duplicate-const-region": ("signal x\nhorizon 1\nconst A = 1\nregion A = ball([0], 1)\nspec true\n", 4, 8,
                               "duplicate name 'A': already declared as a constant"),
    "reserved-region-G": ("signal x, y\nhorizon 1\nregion G = ball([0, 0], 1)\nspec G[0,1] G\n", 3, 8,
                          "'G' is a reserved word and cannot be used as a name here (it is the always operator"),
    "reserved-component-F": ("signal x, F\nhorizon 1\nspec true\n", 1, 11, "'F' is a reserved word"),
    "reserved-const": ("signal x, y\nhorizon 1\nconst until = 2\nspec true\n", 3, 7, "'until' is a reserved word"),
    "operator-as-region": (H + "spec F[0,1] G\n", 4, 14, "'G' is the always operator and needs an interval"),
    # sizes and dimensions
    "dimension-mismatch": ("signal x, y\nhorizon 1\nregion A = ball([0, 0, 0], 1)\nspec A\n", 3, 17,
                           "ball centre has 3 components but the signal has 2; give 2 numbers"),
    "zero-radius": ("signal x, y\nhorizon 1\nregion A = ball([0, 0], 0)\nspec A\n", 3, 25,
                    "ball radius must be positive, got 0"),
    "negative-box": ("signal x, y\nhorizon 1\nregion A = box([0, 0], [1, -1])\nspec A\n", 3, 24,
                     "box half-size must be positive, got -1"),
    "corners-swapped": ("signal x, y\nhorizon 1\nregion A = corners([0, 0], [1, -1])\nspec A\n", 3, 28,
                        "upper corner must exceed the lower corner on every axis"),
    "cylinder-in-2d": ("signal x, y\nhorizon 1\nregion A = cylinder(x, [0, 0], 1)\nspec A\n", 3, 12,
                       "a cylinder needs a 3-D signal; this signal has 2 components"),
    "zero-normal": ("signal x, y\nhorizon 1\nregion A = halfspace([0, 0], 1)\nspec A\n", 3, 22,
                    "half-space normal must not be zero"),
    "zero-distance": (AG + "spec dist(a1, a2) >= 0\n", 3, 22, "distance bound must be positive, got 0"),
    "self-distance": (AG + "spec dist(a1, a1) >= 1\n", 3, 15, "compares an agent with itself"),
    "bearing-reversed": (AG + "spec bearing(a1, a2) in [1, 0]\n", 3, 6, "must have lo < hi"),
    # intervals and horizon
    "a-greater-than-b": (H + "spec F[5,2] A\n", 4, 7, "empty interval [5, 2]: the lower bound exceeds the upper"),
    "negative-bound": (H + "spec G[-1,2] A\n", 4, 8, "interval bound must be non-negative, got -1"),
    "horizon-too-short": ("signal x, y\nhorizon 4\nregion A = ball([0, 0], 1)\nspec F[0,5] A\n", 2, 1,
                          "declared horizon 4 s is shorter than the formula's horizon 5 s; declare 'horizon 5'"),
    "zero-horizon": ("signal x\nhorizon 0\nspec true\n", 2, 9, "horizon must be positive, got 0"),
    # linearity and arithmetic
    "nonlinear-product": ("signal x, y\nhorizon 1\nspec x*y >= 1\n", 3, 6,
                          "product of two signal components; predicates must be linear"),
    "divide-by-signal": ("signal x, y\nhorizon 1\nspec 1/x >= 1\n", 3, 6, "cannot divide by a signal component"),
    "constant-comparison": (H + "spec 1 >= 2\n", 4, 6, "comparison does not involve the signal"),
    "division-by-zero": ("signal x\nhorizon 1\nconst c = 1/0\nspec true\n", 3, 11, "division by zero"),
    "sqrt-negative": ("signal x\nhorizon 1\nconst c = sqrt(-1)\nspec true\n", 3, 11, "sqrt of a negative number"),
    "component-as-number": ("signal x\nhorizon x\nspec true\n", 2, 9, "'x' is a signal component; a number is needed"),
    # structure
    "missing-spec": ("signal x, y\nhorizon 1\n", 2, 10, "missing spec; add e.g. 'spec F[0,10] Goal'"),
    "missing-signal": ("horizon 1\nspec true\n", 2, 1, "the signal must be declared first"),
    "missing-horizon": ("signal x\nspec true\n", 2, 10, "missing horizon declaration; add e.g. 'horizon 20'"),
    "two-specs": (H + "spec A\nspec A\n", 5, 1, "a file has exactly one spec; combine the tasks with '&'"),
    "signal-twice": ("signal x\nsignal y\nhorizon 1\nspec true\n", 2, 1, "the signal is declared twice"),
    "horizon-twice": ("signal x\nhorizon 1\nhorizon 2\nspec true\n", 3, 1, "horizon declared twice"),
}


@pytest.mark.parametrize("key", list(CASES))
def test_error_position_and_message(key: str) -> None:
    text, line, column, fragment = CASES[key]
    with pytest.raises(SpecError) as info:
        parse(text, "case.stl")
    err = info.value
    assert (err.line, err.column) == (line, column), err.render()
    assert fragment in err.message
    rendered = err.render().splitlines()
    assert rendered[0] == f"case.stl:{line}:{column}: error: {err.message}"
    # the offending line, then a caret under the column
    src = text.splitlines()[line - 1]
    assert rendered[1] == "    " + src
    assert rendered[2] == "    " + " " * (column - 1) + "^"


def test_at_least_fifteen_kinds() -> None:
    assert len(CASES) >= 15


@pytest.mark.parametrize("key", ["missing-bracket", "unknown-region", "reserved-region-G",
                                 "horizon-too-short", "nonlinear-product", "missing-spec"])
def test_check_exits_2_without_traceback(key: str, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    text, line, column, fragment = CASES[key]
    path = tmp_path / f"{key}.stl"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    assert f"{path}:{line}:{column}: error: " in err and fragment in err


def test_check_reports_every_failing_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad1, good, bad2 = tmp_path / "bad1.stl", tmp_path / "good.stl", tmp_path / "bad2.stl"
    bad1.write_text(CASES["unknown-region"][0])
    good.write_text(H + "spec F[0,5] A\n")
    bad2.write_text(CASES["zero-radius"][0])
    assert main(["check", str(bad1), str(good), str(bad2), str(tmp_path / "missing.stl")]) == 2
    out, err = capsys.readouterr()
    assert f"{bad1}:4:13: error: unknown region 'B'" in err
    assert f"{bad2}:3:25: error: ball radius must be positive" in err
    assert f"{tmp_path / 'missing.stl'}: error: no such spec file" in err
    assert "3 of 4 files failed" in err
    assert f"{good}: ok" in out
