"""`pinstt check` and `pinstt robustness` end to end (through pinstt.commands.cli.main)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from pinstt.commands.check import grid_spacing
from pinstt.commands.cli import main

SPECS = Path(__file__).resolve().parents[1] / "specs"
CASE_IDS = ["omnibot", "quadrotor", "franka", "formation", "stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2"]


def run(capsys: pytest.CaptureFixture, *argv: str) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``pinstt argv...``."""
    rc = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return rc, out, err


# ---- check --------------------------------------------------------------------------------


@pytest.mark.parametrize("bounds, expected", [
    ([0, 5, 15], 5.0),
    ([0, 18, 23, 120], 1.0),
    ([0, 10, 60, 80, 280, 345, 355, 360], 5.0),
    ([0.5, 1.25], 0.25),
    ([0.1, 0.3], 0.1),
    ([120], 120.0),
    ([], math.inf),
    ([0], math.inf),
    ([1, math.sqrt(2)], None),
])
def test_grid_spacing(bounds: list[float], expected: float | None) -> None:
    got = grid_spacing(bounds)
    assert got == expected if expected is None or math.isinf(expected) else got == pytest.approx(expected)


def test_check_all_case_specs(capsys: pytest.CaptureFixture) -> None:
    rc, out, err = run(capsys, "check", *(str(SPECS / f"{i}.stl") for i in CASE_IDS))
    assert rc == 0 and err == ""
    assert out.count(": ok") == len(CASE_IDS)


@pytest.mark.parametrize("case, horizon, grid", [
    ("omnibot", "365", "5 s"), ("quadrotor", "20", "1 s"), ("franka", "143", "1 s"),
    ("formation", "120", "120 s"), ("stlcg-1", "20", "5 s"), ("stlcg-2", "20", "5 s"),
    ("stlfrag-1", "20", "5 s"), ("stlfrag-2", "20", "5 s"),
])
def test_case_horizon_and_grid(case: str, horizon: str, grid: str, capsys: pytest.CaptureFixture) -> None:
    rc, out, _ = run(capsys, "check", str(SPECS / f"{case}.stl"))
    assert rc == 0
    assert f"the formula looks {horizon} s ahead" in out
    assert f"grid:     {grid}" in out


def test_check_summary(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "task.stl"
    path.write_text("signal x, y\nhorizon 12\nregion Goal = ball([1, 2], 0.5)\n"
                    "region Wall = corners([0, 0], [2, 1]) | halfspace([1, 0], -3)\n"
                    "spec F[0,10] G[0,1.5] Goal & G[0,10] !Wall\n")
    rc, out, _ = run(capsys, "check", str(path))
    assert rc == 0
    assert out.splitlines()[0] == f"{path}: ok"
    assert "signal:   one agent, components x, y (dim 2)" in out
    assert "horizon:  12 s declared; the formula looks 11.5 s ahead" in out
    assert "Goal  ball, radius 0.5 at [1, 2]" in out
    assert "Wall  union of 2: box, size 2 x 1 (half-sizes [1, 0.5]), corners [0, 0] .. [2, 1]; " \
           "half-space, normal [1, 0] . p <= -3" in out
    assert "bounds:   0, 1.5, 10 s" in out
    assert "grid:     0.5 s" in out
    assert "    spec F[0, 10] G[0, 1.5] Goal & G[0, 10] !Wall" in out


def test_check_agents_summary(capsys: pytest.CaptureFixture) -> None:
    rc, out, _ = run(capsys, "check", str(SPECS / "formation.stl"))
    assert rc == 0
    assert "4 agents a1, a2, a3, a4, each with components x, y (flat dim 8" in out
    assert "O      union of 3: ball, radius 1.25 at [5, 2]" in out
    assert "dist(a1, a2) >= 0.2" in out and "bearing(a3, a1) in [" in out


# ---- robustness ---------------------------------------------------------------------------


@pytest.fixture()
def spec(tmp_path: Path) -> Path:
    """``F[0,1] x >= 1 & G[0,1] y <= 3`` over x, y with horizon 1."""
    path = tmp_path / "task.stl"
    path.write_text("signal x, y\nhorizon 1\nspec F[0,1] x >= 1 & G[0,1] y <= 3\n")
    return path


def write_csv(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` and return it."""
    path.write_text(text)
    return path


def test_robustness_csv(spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # F[0,1] x >= 1 -> max(-1, 1, -1) = 1; G[0,1] y <= 3 -> min(3, 2, 1) = 1.5 ... min = 1
    csv = write_csv(tmp_path / "tr.csv", "t,x,y\n0,0,0\n0.5,2,1\n1.0,0,1.5\n")
    rc, out, err = run(capsys, "robustness", str(spec), str(csv))
    assert (rc, err) == (0, "")
    assert out.strip() == "rho(0) = 1  satisfied"


def test_robustness_csv_columns_by_name(spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    csv = write_csv(tmp_path / "tr.csv", "# comment\ntime, vx, y, x\n0, 9, 5, 0\n0.5, 9, 1, 0.5\n1, 9, 1, 0\n")
    rc, out, _ = run(capsys, "robustness", str(spec), str(csv))
    assert rc == 0 and out.strip() == "rho(0) = -2  violated"   # min(-0.5, 3 - 5)


def test_robustness_npz_json(spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "tr.npz"
    np.savez(path, t=np.array([0.0, 0.5, 1.0]), x=np.array([[0.0, 0.0], [2.0, 1.0], [0.0, 1.5]]))
    rc, out, _ = run(capsys, "robustness", str(spec), str(path), "--json")
    assert rc == 0
    got = json.loads(out)
    assert got == {"spec": str(spec), "trajectory": str(path), "t0": 0.0, "dt": 0.5, "samples": 3,
                   "formula_horizon": 1.0, "rho": 1.0, "satisfied": True, "verdict": "satisfied"}


def test_robustness_json_infinite(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec = write_csv(tmp_path / "t.stl", "signal x\nhorizon 1\nspec false | F[0,1] false\n")
    csv = write_csv(tmp_path / "tr.csv", "t,x\n0,1\n1,2\n")
    rc, out, _ = run(capsys, "robustness", str(spec), str(csv), "--json")
    assert rc == 0
    got = json.loads(out)
    assert got["rho"] == "-inf" and got["satisfied"] is False and got["verdict"] == "violated"


def test_robustness_agents_csv(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec = write_csv(tmp_path / "t.stl", "agents a1, a2 : x, y\nhorizon 1\nspec dist(a1, a2) >= 1\n")
    csv = write_csv(tmp_path / "tr.csv", "t,a1.x,a1.y,a2.x,a2.y\n0,0,0,3,4\n0.1,0,0,0,0\n")
    rc, out, _ = run(capsys, "robustness", str(spec), str(csv))
    assert rc == 0 and out.strip() == "rho(0) = 4  satisfied"


@pytest.mark.parametrize("name, text, message", [
    ("missing.csv", "t,x\n0,1\n0.5,1\n1,1\n", "missing column 'y' for the spec's signal (x, y); the header has t, x"),
    ("uneven.csv", "t,x,y\n0,1,1\n0.5,1,1\n1.25,1,1\n",
     "time step is not uniform: t[2] - t[1] = 0.75 s but t[1] - t[0] = 0.5 s"),
    ("notime.csv", "x,y,t\n1,1,0\n", "line 1: the first column must be 't' or 'time', got 'x'"),
    ("nan.csv", "t,x,y\n0,1,1\n0.5,abc,1\n1,1,1\n", "line 3, column 'x': not a number: 'abc'"),
    ("ragged.csv", "t,x,y\n0,1,1\n0.5,1\n", "line 3: 2 values but the header has 3"),
    ("dup.csv", "t,x,y,x\n0,1,1,1\n", "line 1: duplicate column 'x'"),
    ("short.csv", "t,x,y\n0,1,1\n0.5,1,1\n", "signal covers 0.5 s but the formula needs 1 s"),
    ("odd-dt.csv", "t,x,y\n0,1,1\n0.3,1,1\n0.6,1,1\n0.9,1,1\n1.2,1,1\n",
     "interval bound 1 s is not a multiple of the sampling period 0.3 s"),
    ("back.csv", "t,x,y\n0,1,1\n1,1,1\n0.5,1,1\n", "time does not increase"),
    ("one.csv", "t,x,y\n0,1,1\n", "1 sample(s); at least two are needed to know the time step"),
    ("inf.csv", "t,x,y\n0,1,1\n0.5,inf,1\n1,1,1\n", "sample 1 (x) is not finite"),
    ("empty.csv", "", "empty CSV; expected a header 't, x, y'"),
])
def test_robustness_csv_errors(name: str, text: str, message: str, spec: Path, tmp_path: Path,
                               capsys: pytest.CaptureFixture) -> None:
    path = write_csv(tmp_path / name, text)
    rc, out, err = run(capsys, "robustness", str(spec), str(path))
    assert rc == 2 and out == ""
    assert err.startswith(f"pinstt robustness: {path}: ")
    assert message in err


@pytest.mark.parametrize("arrays, message", [
    ({"t": np.arange(3.0)}, "NPZ has no array 'x' (it has: t); expected t (N,) and x (N, dim)"),
    ({"t": np.arange(3.0), "x": np.zeros((3, 3))}, "array x must have shape (N, dim) = (3, 2)"),
    ({"t": np.zeros((3, 1)), "x": np.zeros((3, 2))}, "array t must have shape (N,), got (3, 1)"),
])
def test_robustness_npz_errors(arrays: dict, message: str, spec: Path, tmp_path: Path,
                               capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "tr.npz"
    np.savez(path, **arrays)
    rc, _, err = run(capsys, "robustness", str(spec), str(path))
    assert rc == 2 and f"{path}: " in err and message in err


def test_robustness_missing_files(spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    rc, _, err = run(capsys, "robustness", str(spec), str(tmp_path / "none.csv"))
    assert rc == 2 and f"{tmp_path / 'none.csv'}: no such trajectory file" in err
    rc, _, err = run(capsys, "robustness", str(tmp_path / "none.stl"), str(tmp_path / "none.csv"))
    assert rc == 2 and f"{tmp_path / 'none.stl'}: error: no such spec file" in err
    bad = write_csv(tmp_path / "bad.npz", "not a zip")
    rc, _, err = run(capsys, "robustness", str(spec), str(bad))
    assert rc == 2 and f"{bad}: not a trajectory file (not an NPZ archive" in err


def test_robustness_bad_spec(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    spec = write_csv(tmp_path / "bad.stl", "signal x\nhorizon 1\nspec F[0,1] Goal\n")
    csv = write_csv(tmp_path / "tr.csv", "t,x\n0,1\n1,1\n")
    rc, _, err = run(capsys, "robustness", str(spec), str(csv))
    assert rc == 2
    assert f"{spec}:3:13: error: unknown region 'Goal'" in err
    assert "    spec F[0,1] Goal\n" in err
