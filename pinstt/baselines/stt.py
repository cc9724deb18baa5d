"""STT baseline: the earlier SMT-based spatiotemporal tubes, with their unbounded controller.

As in the prior STT work the tube is a polynomial centre c(t) (Chebyshev basis, degree
``DEGREE`` per axis) with radius r, and its coefficients are found by an SMT solver (z3) from
constraints at sampled times, each tightened by the Lipschitz bound ``VMAX * h / 2`` of the
centre between samples (h the sampling step): c(0) = x0, |c'| <= VMAX, the ball inside the
workspace, inside each target box through its dwell (the times of
:mod:`pinstt.baselines.schedule`: STT needs them fixed) and outside every avoided box (a
disjunction of its faces). The controller is STT's approximation-free law
(Das & Jagtap style, two stages, no input bound): ``v_ref = -k1 ln((1+e)/(1-e))`` on the
normalised position error e = (x - c)/r per axis, then the same on the velocity error.
"""

from __future__ import annotations

import math
import time
from fractions import Fraction

import numpy as np

from pinstt.baselines import schedule
from pinstt.baselines.common import BaselineResult, Task, result_from_rollout, rollout
from pinstt.errors import PlanNotFoundError

DEGREE = 6
RADIUS = 0.05
VMAX = 0.2
SAMPLE = 0.5       # s
TIME_LIMIT = 30.0  # s
K1, K2 = 0.5, 2.0
VEL_FUNNEL = (1.0, 0.2, 1.0)


def _basis(t: np.ndarray, T: float, degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev values and time derivatives (len(t), degree + 1) on [0, T]."""
    s = 2 * np.asarray(t) / T - 1
    V = np.polynomial.chebyshev.chebvander(s, degree)
    D = np.stack([np.polynomial.chebyshev.chebval(s, np.polynomial.chebyshev.chebder(
        np.eye(degree + 1)[k])) * 2 / T for k in range(degree + 1)], axis=1)
    return V, D


def synthesise(task: Task, degree: int = DEGREE, time_limit: float = TIME_LIMIT) -> tuple[
        np.ndarray, float]:
    """Coefficients (2, degree + 1) of the centre from z3; (coeffs, seconds)."""
    import z3

    start = time.perf_counter()
    T = task.horizon
    ts = np.arange(0.0, T + 1e-9, SAMPLE)
    V, D = _basis(ts, T, degree)
    q = lambda a: Fraction(round(float(a) * 1e6), 10 ** 6)  # noqa: E731  exact rationals
    a = [[z3.Real(f"a{i}_{k}") for k in range(degree + 1)] for i in range(2)]
    c = lambda i, j: z3.Sum([q(V[j, k]) * a[i][k] for k in range(degree + 1)])  # noqa: E731
    dc = lambda i, j: z3.Sum([q(D[j, k]) * a[i][k] for k in range(degree + 1)])  # noqa: E731
    s = z3.Solver()
    s.set("timeout", int(time_limit * 1000))
    V0, _ = _basis(np.array([0.0]), T, degree)
    for i in range(2):
        s.add(z3.Sum([q(V0[0, k]) * a[i][k] for k in range(degree + 1)]) == q(task.x0[i]))
    pad = RADIUS + VMAX * SAMPLE / 2
    lo, hi = task.workspace
    pieces = schedule.pieces(task.spec, task.x0, task.workspace)
    for j, t in enumerate(ts):
        for i in range(2):
            s.add(dc(i, j) <= VMAX, dc(i, j) >= -VMAX, c(i, j) >= q(lo + pad), c(i, j) <= q(hi - pad))
        for p in pieces:
            cen, half = p.box.center, p.box.half
            if p.avoid and t <= p.t_off + 1e-9:
                s.add(z3.Or(*[z3.Or(c(i, j) <= q(cen[i] - half[i] - pad),
                                    c(i, j) >= q(cen[i] + half[i] + pad)) for i in range(2)]))
            elif not p.avoid and p.t_star - 1e-9 <= t <= p.t_off + 1e-9:
                for i in range(2):
                    s.add(c(i, j) >= q(cen[i] - half[i] + pad), c(i, j) <= q(cen[i] + half[i] - pad))
    verdict = s.check()
    seconds = time.perf_counter() - start
    if verdict != z3.sat:
        raise PlanNotFoundError(f"STT baseline: z3 answered {verdict} for {task.name} "
                              f"after {seconds:.1f} s")
    m = s.model()
    val = lambda e: float(m.eval(e, model_completion=True).as_fraction())  # noqa: E731
    coeffs = np.array([[val(a[i][k]) for k in range(degree + 1)] for i in range(2)])
    return coeffs, seconds


class SttController:
    """STT's two-stage approximation-free law around the polynomial tube (unbounded input)."""

    def __init__(self, task: Task, coeffs: np.ndarray) -> None:
        """The tube's centre is evaluated from the coefficients at every step."""
        self.T, self.coeffs = task.horizon, coeffs

    @staticmethod
    def _log_map(e: np.ndarray) -> np.ndarray:
        e = np.clip(e, -1 + 1e-6, 1 - 1e-6)
        return np.log((1 + e) / (1 - e))

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """u = -k2 T((v - v_ref) / g_v(t)), v_ref = -k1 T((x - c(t)) / r)."""
        V, _ = _basis(np.array([min(t, self.T)]), self.T, self.coeffs.shape[1] - 1)
        c = self.coeffs @ V[0]
        v_ref = -K1 * self._log_map((x - c) / RADIUS)
        p0, p1, lv = VEL_FUNNEL
        gv = (p0 - p1) * math.exp(-lv * t) + p1
        return -K2 * self._log_map((v - v_ref) / gv)


def run(task: Task, scenario: str, tube: tuple[np.ndarray, float] | None = None) -> BaselineResult:
    """Synthesise (or reuse ``tube``) and run STT's controller on the plant."""
    coeffs, seconds = tube if tube is not None else synthesise(task)
    xs, us, secs = rollout(task, SttController(task, coeffs), scenario)
    note = f"z3, degree {coeffs.shape[1] - 1}, r = {RADIUS:g} m, samples every {SAMPLE:g} s"
    return result_from_rollout("STT (SMT, z3)", task, scenario, seconds, xs, us, secs, note)
