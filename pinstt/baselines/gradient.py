"""Gradient-based trajectory optimisation through differentiable robustness (stlcg style).

As in Leung et al.'s stlcg: the inputs of a coarse-step double-integrator rollout (torch) are
the decision variables, bounded by ``u_max tanh(w)``; Adam ascends the robustness of the
rolled-out path under log-sum-exp min/max (temperature decaying to ``TAU_END``), evaluated by
pinstt's own semantics on the torch backend. The optimised path is then followed by a
saturated PD tracker at the control step.
"""

from __future__ import annotations

import time

import numpy as np

from pinstt.baselines.common import BaselineResult, PDTracker, Task, fine_reference, \
    result_from_rollout, rollout
from pinstt.stl.semantics import robustness

STEP = 0.1
ITERATIONS = 1500
TAU_START, TAU_END = 0.2, 0.005
LEARNING_RATE = 0.2


def optimise(task: Task, step: float = STEP, iterations: int = ITERATIONS, seed: int = 0) -> tuple[
        np.ndarray, float, float]:
    """Optimised inputs (K, 2) at ``step``, their exact robustness at ``step``, seconds taken."""
    import torch

    from pinstt.stl.backend import TorchOps
    from pinstt.tube.soft import SoftTorchOps

    start = time.perf_counter()
    torch.manual_seed(seed)
    K = int(round(task.horizon / step))
    w = torch.nn.Parameter(0.01 * torch.randn(K, 2, dtype=torch.float64))
    opt = torch.optim.Adam([w], lr=LEARNING_RATE)
    x0 = torch.as_tensor(task.x0, dtype=torch.float64)
    exact = TorchOps()

    def path(w: torch.Tensor) -> torch.Tensor:
        u = task.u_max * torch.tanh(w)
        v = torch.cumsum(u * step, 0)
        v_prev = torch.cat([torch.zeros(1, 2, dtype=w.dtype), v[:-1]])
        dx = v_prev * step + 0.5 * step * step * u
        lo, hi = task.workspace
        x = torch.cat([x0[None], x0 + torch.cumsum(dx, 0)])
        return x, lo, hi

    best = (-np.inf, None)
    for i in range(iterations):
        tau = TAU_START * (TAU_END / TAU_START) ** (i / max(1, iterations - 1))
        x, lo, hi = path(w)
        rho = robustness(task.spec, x, step, SoftTorchOps(tau))
        leave = torch.relu(x - hi).sum() + torch.relu(lo - x).sum()
        loss = -rho + 10.0 * leave
        opt.zero_grad()
        loss.backward()
        opt.step()
        with torch.no_grad():
            x, _, _ = path(w)
            r = float(robustness(task.spec, x, step, exact))
            if r > best[0]:
                best = (r, (task.u_max * torch.tanh(w)).detach().numpy().copy())
    return best[1], best[0], time.perf_counter() - start


def run(task: Task, scenario: str, plan: tuple[np.ndarray, float, float] | None = None) -> BaselineResult:
    """Optimise (or reuse ``plan``), then track it with the saturated PD tracker."""
    u, rho, seconds = plan if plan is not None else optimise(task)
    steps = int(round(task.horizon / task.dt))
    x_ref, v_ref, u_ref = fine_reference(task.x0, np.zeros(2), u, STEP, task.dt, steps)
    xs, us, secs = rollout(task, PDTracker(x_ref, v_ref, u_ref, task.dt, task.u_max), scenario)
    note = f"step {STEP:g} s, {ITERATIONS} Adam steps, plan rho {rho:.3f} (at its step)"
    return result_from_rollout("Gradient (stlcg) + PD", task, scenario, seconds, xs, us, secs,
                               note, plan_rho=rho)
