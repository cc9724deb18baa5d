"""MILP baseline (Raman et al. 2015): plan once with the model, then execute open loop or tracked."""

from __future__ import annotations

import time

import numpy as np

from pinstt.baselines.common import (BaselineResult, PDTracker, Task, fine_reference, open_loop,
                                     result_from_rollout, rollout)
from pinstt.baselines.stl_milp import MilpPlan, StlMilp
from pinstt.errors import PlanNotFoundError

STEP = 0.5        # s, the plan's time step (finer steps: see benchmarks/compare_methods.py)
TIME_LIMIT = 120.0


def plan(task: Task, step: float = STEP, time_limit: float = TIME_LIMIT) -> tuple[MilpPlan, float]:
    """Build and solve the robustness-maximising MILP; (plan, offline seconds incl. building)."""
    start = time.perf_counter()
    milp = StlMilp(task.spec, task.x0, task.u_max, step, task.workspace)
    result = milp.solve(time_limit)
    seconds = time.perf_counter() - start
    if result is None:
        raise PlanNotFoundError(f"MILP baseline: no plan for {task.name} within {time_limit:g} s")
    return result, seconds


def execute(task: Task, milp_plan: MilpPlan, offline_s: float, scenario: str,
            tracked: bool) -> BaselineResult:
    """Run the plan on the plant: its inputs replayed (open loop) or followed by a saturated PD."""
    steps = int(round(task.horizon / task.dt))
    x_ref, v_ref, u_ref = fine_reference(task.x0, np.zeros(2), milp_plan.u, milp_plan.step,
                                         task.dt, steps)
    policy = (PDTracker(x_ref, v_ref, u_ref, task.dt, task.u_max) if tracked
              else open_loop(u_ref, task.dt))
    xs, us, secs = rollout(task, policy, scenario)
    method = "MILP + PD" if tracked else "MILP (open loop)"
    note = (f"step {milp_plan.step:g} s, HiGHS {milp_plan.status}, {milp_plan.binaries} binaries, "
            f"plan rho {milp_plan.rho:.3f}")
    return result_from_rollout(method, task, scenario, offline_s, xs, us, secs, note,
                               plan_rho=milp_plan.rho, status=milp_plan.status)
