"""Windowed planning (pinstt/plan/windows.py): which formulas split into windows, and a long
tour planned window by window satisfies the whole task."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.plan import nnf, timing
from pinstt.plan.nnf import to_nnf
from pinstt.plan.problem import check_step, default_floor
from pinstt.plan.search import plan_windows
from pinstt.plan.settings import plan_settings
from pinstt.plan.windows import split
from pinstt.stl import parse as parse_text
from pinstt.stl.semantics import robustness

SETTINGS = """\
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 0.5
  disturbance_bound: 0.02
  initial_state: [0, 0]
"""


def tour(stops: int) -> str:
    """Boxes 5 m apart, one per 20 s window, an obstacle beside the line."""
    regions = "\n".join(f"region R{i} = corners([{5 * i + 4.5}, -0.5], [{5 * i + 5.5}, 0.5])"
                        for i in range(stops))
    parts = " & ".join(f"F[{20 * i},{20 * (i + 1)}] R{i}" for i in range(stops))
    return (f"signal x, y\nhorizon {20 * stops}\n{regions}\nregion O = corners([7, 1.5], [8, 2.5])"
            f"\nspec {parts} & G[0,{20 * stops}] !O\n")


def windows_of(text: str) -> list[tuple[float, float]]:
    spec = parse_text(text)
    return [(w.start, w.end) for w in split(to_nnf(spec.formula), float(spec.horizon))]


def test_a_tour_splits_into_its_windows_and_the_always_into_each() -> None:
    spec = parse_text(tour(4))
    parts = split(to_nnf(spec.formula), float(spec.horizon))
    assert [(w.start, w.end) for w in parts] == [(0, 20), (20, 40), (40, 60), (60, 80)]
    for w in parts:
        shifted = [c for c in w.formula.args if isinstance(c, nnf.EventuallyN)]
        kept = [c for c in w.formula.args if isinstance(c, nnf.AlwaysN)]
        assert [(c.a, c.b) for c in shifted] == [(0.0, 20.0)]
        assert [(c.a, c.b) for c in kept] == [(0.0, 20.0)]


def test_what_reads_across_windows_is_not_split() -> None:
    region = "region A = ball([1, 0], 0.5)\nregion B = ball([3, 0], 0.5)\n"
    # a recurrence reads the whole horizon; an until reads from t = 0; nested windows overlap
    assert windows_of(f"signal x, y\nhorizon 60\n{region}spec G[0,40] (F[0,20] A & F[0,20] B)\n") \
        == [(0, 60)]
    assert windows_of(f"signal x, y\nhorizon 60\n{region}"
                      "spec (!B U[0,30] A) & F[40,60] B\n") == [(0, 30), (30, 60)]
    assert windows_of(f"signal x, y\nhorizon 60\n{region}"
                      "spec F[0,20] G[0,25] A & F[30,60] B\n") == [(0, 60)]
    # an eventually of an always whose inner window opens late: the window starts later
    assert windows_of(f"signal x, y\nhorizon 60\n{region}"
                      "spec F[0,10] A & F[20,30] G[0,5] B & F[40,50] A\n") \
        == [(0, 10), (10, 35), (35, 60)]


def test_a_long_tour_is_planned_window_by_window_and_satisfies_the_whole_task(
        tmp_path: Path) -> None:
    (tmp_path / "task.stl").write_text(tour(8))
    (tmp_path / "task.yaml").write_text(SETTINGS)
    case, spec = load_case_and_spec(tmp_path / "task.yaml")
    floor, dt = default_floor(spec), check_step(spec)
    result = plan_windows(spec, case, plan_settings(case), floor, dt, [], None)
    assert result is not None and result.encoding == "rest" and result.robustness > 0
    assert {a.window for a in result.attempts} >= {(0.0, 20.0), (140.0, 160.0)}
    dt = result.dt / 2
    fine = np.arange(int(round(spec.horizon / dt)) + 1) * dt
    x, _, _ = timing.sample(result.knot_times, result.knots, result.kappa, fine)
    assert float(robustness(spec, x, dt)) >= 0.9 * result.floor > 0
    assert np.all(result.peak_velocity <= result.vmax * (1 + 1e-6))
    assert np.all(result.peak_acceleration <= result.amax * (1 + 1e-6))
    assert np.all(np.diff(result.knot_times) >= 0) and result.knot_times[-1] == spec.horizon
