"""The smooth encoding (pinstt/plan/spline.py) and the planner's tasks the rest-to-rest one cannot
plan: a recurrence, a two-key door puzzle; the spline's exact rates; counts that grow with the
task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pinstt.errors import PlanNotFoundError
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.plan.search import plan, recurrent, segment_counts
from pinstt.plan.settings import DEFAULT_SEGMENTS
from pinstt.plan.spline import spline_peaks, spline_sample
from pinstt.stl import parse as parse_text
from pinstt.stl.backend import NUMPY
from pinstt.stl.semantics import robustness, shape_distance

SETTINGS = """\
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 0.5
  disturbance_bound: 0.02
  initial_state: [0, 0]
{extra}"""

#: A and B must both be visited in every 20 s window until t = 80: a loop
RECURRENCE = """signal x, y
horizon 80
region A = ball([0, 0], 1.0)
region B = ball([5, 0], 1.0)
spec G[0,60] (F[0,20] A & F[0,20] B)
"""

#: each door may be entered only after its key; walls leave the doors as the only ways through
DOORS = """signal x, y
horizon 80
region K1 = corners([0.5, 2.5], [1.5, 3.5])
region K2 = corners([4.5, -3.5], [5.5, -2.5])
region D1 = corners([2.5, -1], [3, 1])
region D2 = corners([7, -1], [7.5, 1])
region Goal = corners([9, -0.5], [10, 0.5])
region W1 = corners([2.5, 1], [3, 4.5])
region W2 = corners([2.5, -4.5], [3, -1])
region W3 = corners([7, 1], [7.5, 4.5])
region W4 = corners([7, -4.5], [7.5, -1])
region W5 = corners([4.5, -1.5], [5.5, 1.5])
spec (!D1 U[0,80] K1) & (!D2 U[0,80] K2) & F[0,80] Goal
   & G[0,80] !(W1 | W2 | W3 | W4 | W5)
"""


def make_case(tmp_path: Path, spec: str, extra: str = "") -> tuple:
    (tmp_path / "task.stl").write_text(spec)
    (tmp_path / "task.yaml").write_text(SETTINGS.format(extra=extra))
    return load_case_and_spec(tmp_path / "task.yaml")


def satisfies_finely(spec, result) -> None:  # noqa: ANN001
    """The plan, resampled ten times finer from its own definition, keeps most of its floor
    and its limits; it starts at x0, at rest."""
    dt = result.dt / 10
    fine = np.arange(int(round(spec.horizon / dt)) + 1) * dt
    x = np.stack([np.interp(fine, result.t, result.x[:, d]) for d in range(result.x.shape[1])], 1)
    assert float(robustness(spec, x, dt)) >= 0.5 * result.floor > 0
    assert np.all(result.peak_velocity <= result.vmax * (1 + 1e-6))
    assert np.all(result.peak_acceleration <= result.amax * (1 + 1e-6))
    assert np.allclose(result.x[0], 0) and np.allclose(result.v[0], 0)


def test_a_recurrence_gets_a_smooth_plan(tmp_path: Path) -> None:
    case, spec = make_case(tmp_path, RECURRENCE, "plan: {time_limit: 60}\n")
    assert recurrent(spec.formula)
    result = plan(spec, case)
    assert result.encoding == "smooth" and result.robustness > 0
    satisfies_finely(spec, result)


#: a recurrence with room: A and B 3.4 m apart, 25 s windows (about 0.3 m/s needed)
LOOSE_RECURRENCE = """signal x, y
horizon 75
region A = ball([0, 0], 0.6)
region B = ball([2.77, 1.93], 0.6)
spec G[0,50] (F[0,25] A & F[0,25] B)
"""


def test_a_smooth_plan_keeps_its_acceleration_low_and_changes_it_rarely(tmp_path: Path) -> None:
    """The tube fitted to the plan must keep within the tracking proof's acceleration budget,
    so a plan with room uses little of its limit (not bang-bang at the limit), and bends at
    few knots (each change of acceleration is a corner the tube's network must resolve)."""
    case, spec = make_case(tmp_path, LOOSE_RECURRENCE, "plan: {time_limit: 60}\n")
    result = plan(spec, case)
    assert result.encoding == "smooth"
    satisfies_finely(spec, result)
    assert np.all(result.peak_acceleration <= 0.6 * result.amax)
    pieces = result.segments
    mids = (np.arange(pieces) + 0.5) * result.kappa
    acc = np.diff(result.v, axis=0) / result.dt
    a = np.stack([np.interp(mids, result.t[:-1] + result.dt / 2, acc[:, d])
                  for d in range(acc.shape[1])], 1)
    changes = int(np.sum(np.any(np.abs(np.diff(a, axis=0)) > 1e-3 * result.amax, axis=1)))
    assert changes <= pieces // 4


def test_the_rest_to_rest_encoding_alone_cannot_plan_the_recurrence(tmp_path: Path) -> None:
    case, spec = make_case(tmp_path, RECURRENCE,
                           "plan: {time_limit: 10, pieces: 0, segments: [2, 4, 8]}\n")
    with pytest.raises(PlanNotFoundError):
        plan(spec, case)


def test_a_two_key_door_puzzle_gets_a_plan(tmp_path: Path) -> None:
    case, spec = make_case(tmp_path, DOORS, "  workspace: [[-1, 11], [-4.5, 4.5]]\n"
                                            "plan: {time_limit: 60}\n")
    result = plan(spec, case)
    assert result.robustness > 0
    satisfies_finely(spec, result)
    # both keys are reached before their doors (the sampled until, independently)
    regions = dict(spec.regions)

    def first(name: str) -> float:
        inside = shape_distance(NUMPY, regions[name], result.x) > 0
        return float(result.t[np.argmax(inside)]) if inside.any() else np.inf

    assert first("K1") < first("D1") < np.inf and first("K2") < first("D2") < np.inf


def test_the_spline_is_c1_and_its_rates_are_exact() -> None:
    rng = np.random.default_rng(3)
    P = np.cumsum(rng.normal(size=(12, 2)), axis=0)
    P[1] = P[0]
    D = 0.5
    t = np.linspace(0, 10 * D, 4001)
    x, v, a = spline_sample(P, D, t)
    knots = np.arange(11) * D
    xk, vk, _ = spline_sample(P, D, knots)
    assert np.allclose(xk, (P[:-1] + P[1:]) / 2) and np.allclose(vk[0], 0)
    assert np.allclose(np.gradient(x, t, axis=0)[1:-1], v[1:-1], atol=2e-2)
    vel, acc = spline_peaks(P, D)
    # no jump in velocity: between samples it changes by at most the peak acceleration's share
    assert np.all(np.abs(np.diff(v, axis=0)) <= acc * (t[1] - t[0]) * (1 + 1e-6))
    assert np.allclose(np.max(np.abs(v), axis=0), vel, rtol=1e-3)
    assert np.allclose(np.max(np.abs(a), axis=0), acc)


def test_segment_counts_grow_with_the_visits() -> None:
    stops = " & ".join(f"F[{20 * i},{20 * (i + 1)}] R{i}" for i in range(8))
    regions = "\n".join(f"region R{i} = ball([{5 * i}, 0], 0.5)" for i in range(8))
    spec = parse_text(f"signal x, y\nhorizon 160\n{regions}\nspec {stops}\n")
    counts = segment_counts(spec, DEFAULT_SEGMENTS)
    assert counts[:len(DEFAULT_SEGMENTS)] == DEFAULT_SEGMENTS and counts[-1] >= 17
    assert segment_counts(parse_text(
        "signal x, y\nhorizon 10\nregion A = ball([1, 0], 0.5)\nspec F[0,10] A\n"),
        DEFAULT_SEGMENTS) == DEFAULT_SEGMENTS
