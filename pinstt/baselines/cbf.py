"""CBF baseline: time-varying control barrier functions for the STL fragment, a QP per step.

Lindemann & Dimarogonas (2018) build one barrier b(p, t) from the formula's pieces
(:mod:`pinstt.baselines.schedule`) and keep b >= 0 by a QP per step. Their barrier has relative
degree one; the benchmarks' double integrator gives it relative degree two, so the constraint
here is the standard higher-order CBF condition (Xiao & Belta 2019)
``b'' + (a1 + a2) b' + a1 a2 b >= 0``, affine in u. The QP, solved by OSQP, is
``min |u - u_nom|^2 + w s^2`` subject to that condition relaxed by a slack s >= 0 and
``|u_i| <= u_max`` (u_nom = -k v damps), so the input limit holds and the barrier gives way
when the two conflict. Avoid pieces (``G !Blue``) are not concave, outside the published
fragment; they are included all the same.
"""

from __future__ import annotations

import time

import numpy as np

from pinstt.baselines import schedule
from pinstt.baselines.common import BaselineResult, Task, result_from_rollout, rollout

ALPHA = (1.0, 1.0)
DAMPING = 0.3
SLACK_WEIGHT = 1e4


class CbfQp:
    """The per-step QP as an OSQP problem whose data are updated each step."""

    def __init__(self, task: Task, alpha: tuple[float, float] = ALPHA, bounded: bool = True) -> None:
        """Set up OSQP once: variables (u_x, u_y, s); ``bounded=False`` drops |u_i| <= u_max."""
        import osqp
        from scipy import sparse

        self.pieces = schedule.pieces(task.spec, task.x0, task.workspace)
        self.a1, self.a2 = alpha
        self.u_max = task.u_max if bounded else 1e3
        P = sparse.diags([2.0, 2.0, 2.0 * SLACK_WEIGHT]).tocsc()
        # columns: u_x (rows 0, 1), u_y (rows 0, 2), s (rows 0, 3); values updated in place
        self.A = sparse.csc_matrix((np.array([1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
                                    np.array([0, 1, 0, 2, 0, 3]), np.array([0, 2, 4, 6])),
                                   shape=(4, 3))
        inf = np.inf
        self.l = np.array([-inf, -self.u_max, -self.u_max, 0.0])
        self.u = np.array([inf, self.u_max, self.u_max, inf])
        self.solver = osqp.OSQP()
        self.solver.setup(P, np.zeros(3), self.A, self.l, self.u, verbose=False,
                          eps_abs=1e-6, eps_rel=1e-6, polishing=False)
        self.slack_used = 0.0
        self.min_b = np.inf

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The QP's input at (t, x, v)."""
        b, g, H, bt, btt, gpt = schedule.derivatives(self.pieces, x, t)
        self.min_b = min(self.min_b, b)
        bdot = g @ v + bt
        drift = v @ H @ v + 2 * gpt @ v + btt
        rhs = -drift - (self.a1 + self.a2) * bdot - self.a1 * self.a2 * b
        lower = self.l.copy()
        lower[0] = rhs
        self.solver.update(q=np.array([2 * DAMPING * v[0], 2 * DAMPING * v[1], 0.0]),
                           Ax=np.array([g[0], 1.0, g[1], 1.0, 1.0, 1.0]), l=lower)
        sol = self.solver.solve(raise_error=False)
        z = sol.x
        if z is None or not np.all(np.isfinite(z)):
            return np.zeros(2)
        self.slack_used = max(self.slack_used, float(z[2]))
        return np.clip(z[:2], -self.u_max, self.u_max)


def run(task: Task, scenario: str, bounded: bool = True) -> BaselineResult:
    """Closed-loop CBF-QP on the plant (offline: building the barrier and the solver).

    ``bounded=False`` is the published QP without an input constraint (the paper's CBF row).
    """
    start = time.perf_counter()
    policy = CbfQp(task, bounded=bounded)
    offline = time.perf_counter() - start
    xs, us, secs = rollout(task, policy, scenario)
    note = f"HOCBF a = {ALPHA}, max slack {policy.slack_used:.3g}, min b {policy.min_b:.3g}"
    method = "CBF-QP" if bounded else "CBF-QP (no input bound)"
    return result_from_rollout(method, task, scenario, offline, xs, us, secs, note)
