"""PPC baseline: prescribed-performance (funnel) control on robustness (Lindemann et al. 2017).

The fragment's smooth time-varying robustness r(p, t) (:mod:`pinstt.baselines.schedule`, the
pieces' smooth minimum, its timing carried by the pieces' levels) is kept inside the funnel
``-rho(t) + r_max < r < r_max``; here ``rho = r_max``, so the funnel's floor is r = 0 (the task
satisfied) and r_max lies above anything r attains. The normalised error
``xi = (r - r_max) / rho`` in (-1, 0) is mapped by ``eps = ln(-(1 + xi) / xi)`` and the
position-level law ``v_ref = -k eps grad r`` drives r up, harder the nearer the floor. The benchmark plant is a double integrator, so
that law is a velocity reference, tracked by a second prescribed-performance loop on the
velocity error (the standard backstepping extension, Bechlioulis & Rovithakis 2014). Neither
loop bounds the input (none does in the published law). Defined for the fragment only, here
the reach tasks stlfrag-1 and stlfrag-2; tasks with avoid parts are N/A, as in the paper.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pinstt.baselines import schedule
from pinstt.baselines.common import BaselineResult, Task, result_from_rollout, rollout

R_MAX = 3.0        # m, above any value of r here (h <= 0.25, levels >= -2.8)
K_POS, K_VEL = 0.3, 1.0
VEL_FUNNEL = (2.0, 0.3, 1.0)   # (start, end, rate) of the velocity-error funnel


def covered(task: Task) -> bool:
    """True when every conjunct is a reach task (the PPC fragment used here)."""
    try:
        return not any(p.avoid for p in schedule.pieces(task.spec, task.x0, task.workspace))
    except Exception:  # noqa: BLE001 - outside the fragment
        return False


def _transform(xi: float) -> float:
    """ln(-(1 + xi) / xi) for xi in (-1, 0), clamped just inside the funnel."""
    xi = min(max(xi, -1 + 1e-6), -1e-6)
    return math.log(-(1 + xi) / xi)


class Funnel:
    """The two-loop prescribed-performance law (knows no model, only r and its gradient)."""

    def __init__(self, task: Task) -> None:
        """The fragment's pieces; counts the steps outside the funnel."""
        self.pieces = schedule.pieces(task.spec, task.x0, task.workspace)
        self.left = 0
        self.left_v = 0

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """u from the robustness funnel (velocity reference) and the velocity funnel."""
        r, g, *_ = schedule.derivatives(self.pieces, x, t)
        xi = (r - R_MAX) / R_MAX
        self.left += not (-1 < xi < 0)
        v_ref = -K_POS * _transform(xi) * g
        p0, p1, lv = VEL_FUNNEL
        gv = (p0 - p1) * math.exp(-lv * t) + p1
        e = (v - v_ref) / gv
        self.left_v += bool(np.any(np.abs(e) >= 1))
        eps = np.array([math.log((1 + min(max(a, -1 + 1e-6), 1 - 1e-6))
                                 / (1 - min(max(a, -1 + 1e-6), 1 - 1e-6))) for a in e])
        return -K_VEL * eps


def run(task: Task, scenario: str) -> BaselineResult:
    """Closed-loop PPC (offline: building the funnel)."""
    start = time.perf_counter()
    policy = Funnel(task)
    offline = time.perf_counter() - start
    xs, us, secs = rollout(task, policy, scenario)
    note = (f"robustness funnel left at {policy.left} steps, velocity funnel at "
            f"{policy.left_v} (error clamped there)")
    return result_from_rollout("PPC", task, scenario, offline, xs, us, secs, note)
