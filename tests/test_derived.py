"""Derived defaults (pinstt/case/defaults.py): computed on load from the limits and the spec."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pinstt.case.config import load_case
from pinstt.errors import ConfigError
from pinstt.stl import ir, parse_file

SPEC = """signal x, y
horizon {T}
region Goal = corners([3, 3], [{hi}, {hi}])
region O = corners([1, 1], [2, 2])
spec F[0,{a}] Goal & G[0,{T}] !O
"""
SYSTEM = ("system: {model: double_integrator, velocity_limit: 1.0, acceleration_limit: 0.5, "
          "disturbance_bound: 0.02, initial_state: [0, 0]}\n")


def write(tmp_path: Path, T: float = 40, a: float = 30, hi: float = 3.6, extra: str = "") -> Path:
    (tmp_path / "task.stl").write_text(SPEC.format(T=T, a=a, hi=hi))
    parse_file(tmp_path / "task.stl")  # the derivation needs a spec that parses
    path = tmp_path / "task.yaml"
    path.write_text(SYSTEM + extra)
    return path


def test_rates_leave_room_in_feas1(tmp_path: Path) -> None:
    case = load_case(write(tmp_path))
    l_c, l_r = case.tube["L_c"], case.tube["L_r"]
    gamma = float(case.controller["p_v"])
    kappa = case.controller["kappa"]
    beta = kappa * gamma * math.sqrt(2)
    # feas1 of a tube at its full rates stays below the velocity limit
    assert l_c + (l_r + beta) / kappa + gamma < 1.0
    assert 0.5 < l_c < 1.0 and 0 < l_r < l_c


def test_stated_values_win(tmp_path: Path) -> None:
    case = load_case(write(tmp_path, extra="tube: {L_c: 0.3, grid_spacing: 0.1, width: 16}\n"
                                           "training: {max_epochs: 7}\n"))
    assert case.tube["L_c"] == 0.3 and case.tube["grid_spacing"] == 0.1
    assert case.tube["width"] == 16 and case.training["max_epochs"] == 7
    assert case.tube["L_r"] > 0  # the other rate is still derived


@pytest.mark.parametrize("T, a, hi", [(40, 30, 3.6), (100, 37.5, 4.0), (20, 7.3, 3.3)])
def test_grid_divides_bounds_and_keeps_inflation_small(tmp_path: Path, T: float, a: float,
                                                        hi: float) -> None:
    case = load_case(write(tmp_path, T, a, hi))
    spec = parse_file(case.spec_path)
    d = case.tube["grid_spacing"]
    for bound in ir.interval_bounds(spec.formula) | {spec.horizon}:
        assert abs(bound / d - round(bound / d)) < 1e-9
    inflation = (case.tube["L_c"] + case.tube["L_r"]) * d / 2
    assert inflation <= min(0.04, 0.1 * (hi - 3) / 2) + 1e-12
    assert spec.horizon / d >= 200 - 1e-9


def test_longer_tasks_get_more_epochs(tmp_path: Path) -> None:
    short = load_case(write(tmp_path, 20, 10)).training
    long = load_case(write(tmp_path, 100, 50)).training
    assert long["max_epochs"] > short["max_epochs"] and long["patience"] > short["patience"]


def test_arm_needs_stated_rates(tmp_path: Path) -> None:
    (tmp_path / "arm.stl").write_text("signal x, y, z\nhorizon 10\n"
                                      "spec F[0,10] (x >= 0.4)\n")
    path = tmp_path / "arm.yaml"
    path.write_text("system: {model: franka, initial_state: [0.3, 0, 0.5]}\n")
    with pytest.raises(ConfigError, match="tube.L_c' is required"):
        load_case(path)


def test_no_plan_record_reads_as_none(tmp_path: Path) -> None:
    from pinstt.files.artifacts import make_meta
    from pinstt.plan.store import plan_found, read_plan, write_no_plan

    path = tmp_path / "plan.npz"
    write_no_plan(path, "no plan found within 1 s", make_meta("plan", {}, seed=None))
    assert not plan_found(path)
    stored, meta = read_plan(path)
    assert stored is None and meta["kind"] == "plan"


def test_plan_acceleration_within_tracking_budget(tmp_path: Path) -> None:
    from pinstt.certify.design import drift_budget
    from pinstt.certify.tracking import tracking_setup
    from pinstt.plan.problem import acceleration_limits

    case = load_case(write(tmp_path))
    spec = parse_file(case.spec_path)
    amax = acceleration_limits(spec, case)
    setup = tracking_setup(case, spec)
    budget = drift_budget(setup.q_v, setup, setup.tolerance) - setup.w_bar
    assert np.all(amax < 0.5) and np.all(amax <= budget)


def test_plan_cap_does_not_import_torch(tmp_path: Path) -> None:
    import subprocess
    import sys

    path = write(tmp_path)
    code = ("import sys; from pinstt.pipeline.preflight import load_case_and_spec; "
            "from pinstt.plan.problem import acceleration_limits; "
            f"c, s = load_case_and_spec({str(path)!r}); acceleration_limits(s, c); "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
