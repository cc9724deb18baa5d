"""The continuous-time check of `pinstt simulate` (pinstt.sim.continuous): an exit between two
control samples is found, the Lipschitz bound between checks is sound, and the verdict uses it."""

from __future__ import annotations

import numpy as np

from pinstt.sim.continuous import ContinuousCheck
from pinstt.sim.guarantee import judge
from pinstt.systems.double_integrator import DoubleIntegrator


def _still_tube(t):  # noqa: ANN001, ANN202 - a ball of radius 1 at the origin
    n = np.size(t)
    return np.zeros((n, 2)), np.ones(n), np.zeros((n, 2)), np.zeros(n)


def _one_step(v0: float, u: float, substeps: int) -> tuple[ContinuousCheck, np.ndarray]:
    """x(0) = 0.95 moving out at v0, pulled back by u over dt = 0.1: x(s) = 0.95 + v0 s - u s^2/2."""
    plant = DoubleIntegrator(2, np.full(2, 10.0), np.full(2, 100.0), np.array([0.95, 0.0]),
                             np.array([v0, 0.0]))
    t = np.array([0.0, 0.1])
    check = ContinuousCheck(_still_tube, t, substeps, 1, 1, (0.0, 0.0), None)
    m0 = plant.measure()
    plant.step(np.array([[-u, 0.0]]), 0.1, 0.0)
    m1 = plant.measure()
    check.step(0, plant, None, m0.x, m0.v, m1.x, m1.v)
    return check, m1.x


def test_an_exit_between_two_samples_is_found() -> None:
    check, end = _one_step(2.4, 40.0, 10)
    assert np.linalg.norm(end) < 1.0  # both samples inside: the old check saw nothing
    s = check.summary()
    assert s["method"] == "sub-sampled" and s["tube"]["exits"] == 1
    assert s["tube"]["min_margin"] < -0.02  # the peak 0.95 + 2.4^2 / 80 = 1.022 at s = 0.06
    verdict = judge({"tube": {"exits": 0, "min_margin": 0.01}, "input": {"violations": 0},
                     "funnel": {"rollouts_outside": 0}, "continuous": s}, True, [])
    assert verdict["violated"] and "between samples" in verdict["broken"][0]
    assert "interior times" in verdict["checked"]


def test_the_lower_bound_between_checks_is_below_the_true_margin() -> None:
    for v0, u in ((1.0, 40.0), (2.0, 40.0), (0.5, 5.0)):
        check, _ = _one_step(v0, u, 4)
        s = np.linspace(0.0, 0.1, 10001)
        true = 1.0 - np.abs(0.95 + v0 * s - 0.5 * u * s * s)
        assert check.summary()["tube"]["continuous_lower_bound"] <= true.min() + 1e-12


def test_a_plant_without_its_motion_between_samples_is_checked_at_the_samples_only() -> None:
    class Sampled:
        pass

    check = ContinuousCheck(_still_tube, np.array([0.0, 0.1]), 8, 1, 1, (0.0, 0.0), None)
    x = np.array([[0.5, 0.0]])
    check.step(0, Sampled(), None, x, np.zeros((1, 2)), x, np.zeros((1, 2)))
    s = check.summary()
    assert s["method"] == "samples" and s["substeps"] == 1 and "samples only" in s["how"]
