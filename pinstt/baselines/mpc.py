"""MPC baseline (Raman et al. 2014): the per-step STL MILP re-solved in receding horizon.

Every ``step`` seconds the measured position and velocity are pinned, with the positions
already visited at the earlier steps (the formula is judged on the whole run), the rest of the
horizon re-planned under a per-solve time limit, and the first input applied (zero-order hold)
until the next solve; a solve that returns nothing keeps the previous plan's next input.
"""

from __future__ import annotations

import time

import numpy as np

from pinstt.baselines.common import BaselineResult, Task, result_from_rollout, rollout
from pinstt.baselines.stl_milp import StlMilp

STEP = 1.0
SOLVE_LIMIT = 2.0


class RecedingHorizon:
    """The MPC policy: re-solves at every coarse step, records its solve times."""

    def __init__(self, task: Task, step: float = STEP, solve_limit: float = SOLVE_LIMIT) -> None:
        """No solve yet; ``solve_seconds`` collects each solve's wall time."""
        self.task, self.step, self.limit = task, step, solve_limit
        self.per = int(round(step / task.dt))
        self.past_x: list[np.ndarray] = []
        self.plan_u: np.ndarray | None = None
        self.solve_seconds: list[float] = []
        self.failures = 0
        self.u = np.zeros(2)

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Re-plan on the coarse grid, else hold the current input."""
        k_fine = int(round(t / self.task.dt))
        if k_fine % self.per:
            return self.u
        k = k_fine // self.per
        start = time.perf_counter()
        past = np.array(self.past_x + [np.asarray(x, dtype=float)])
        plan = None
        if k < int(round(self.task.horizon / self.step)):
            milp = StlMilp(self.task.spec, self.task.x0, self.task.u_max, self.step,
                           self.task.workspace, past=past, v_now=v)
            plan = milp.solve(self.limit)
        self.solve_seconds.append(time.perf_counter() - start)
        if plan is not None:
            self.plan_u = plan.u[k:]
        elif self.plan_u is not None and len(self.plan_u) > 1:
            self.plan_u = self.plan_u[1:]
            self.failures += 1
        self.u = self.plan_u[0] if self.plan_u is not None and len(self.plan_u) else np.zeros(2)
        self.past_x.append(np.asarray(x, dtype=float))
        return self.u


def run(task: Task, scenario: str, step: float = STEP, solve_limit: float = SOLVE_LIMIT) -> BaselineResult:
    """Closed-loop MPC on the plant; all time is online (the first solve included)."""
    policy = RecedingHorizon(task, step, solve_limit)
    xs, us, secs = rollout(task, policy, scenario)
    note = (f"step {step:g} s, {solve_limit:g} s per solve, {len(policy.solve_seconds)} solves, "
            f"{policy.failures} without a plan, max solve {max(policy.solve_seconds):.2f} s")
    return result_from_rollout("MPC", task, scenario, 0.0, xs, us, secs, note,
                               solves=len(policy.solve_seconds))
