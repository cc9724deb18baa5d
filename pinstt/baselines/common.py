"""The benchmark plant, its scenarios and the result every baseline returns (paper Sec. 6)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from pinstt.stl import ir
from pinstt.stl.parser import parse_file
from pinstt.stl.semantics import robustness
from pinstt.systems.double_integrator import DoubleIntegrator, from_config

#: Step of the closed loop (s), the benchmarks' input limit per axis and their start.
DT = 0.01
U_MAX = 0.75
X0 = (-1.0, -1.0)
WORKSPACE = (-1.5, 1.5)

#: Scenarios every model-based baseline runs: nominal, heavier robot, bounded disturbance.
SCENARIOS: dict[str, dict[str, Any]] = {
    "nominal": {"disturbance": "none"},
    "mass+30%": {"disturbance": "none", "mass_ratio": 1.3},
    "disturbed": {"disturbance": "random", "bound": 0.1, "seed": 1},
}

#: A feedback law: (t, x (2,), v (2,)) -> u (2,).
Policy = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Task:
    """A benchmark task: the spec, start, input limit, workspace and closed-loop step."""

    name: str
    spec: ir.Spec
    x0: np.ndarray
    u_max: float = U_MAX
    workspace: tuple[float, float] = WORKSPACE
    dt: float = DT

    @property
    def horizon(self) -> float:
        """t_f (s), the spec's horizon."""
        return float(self.spec.horizon)

    def robustness(self, x: np.ndarray) -> float:
        """pinstt's robustness of a trajectory x (N, 2) sampled at ``dt``."""
        return float(robustness(self.spec, np.asarray(x, dtype=float), self.dt))


def load_task(name: str, specs_dir: str | Path = "specs", x0: tuple[float, float] = X0) -> Task:
    """The benchmark ``specs/<name>.stl`` with the paper's start and input limit."""
    spec = parse_file(Path(specs_dir) / f"{name}.stl")
    return Task(name, spec, np.asarray(x0, dtype=float))


@dataclass
class BaselineResult:
    """One method's run on one task and scenario.

    trajectory: (N, 2) positions at the closed loop's step; inputs: (N-1, 2) applied inputs.
    offline_s: synthesis before the robot moves; online_s: total time the controller spent
    while it moved (sum over steps); online_per_step_s its mean per step.
    """

    method: str
    task: str
    scenario: str
    offline_s: float
    online_s: float
    trajectory: np.ndarray
    inputs: np.ndarray
    robustness: float
    satisfied: bool
    online_per_step_s: float = 0.0
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def max_input(self) -> float:
        """max |u_i| over the run (the paper's per-axis input measure)."""
        return float(np.max(np.abs(self.inputs))) if self.inputs.size else 0.0


def make_plant(task: Task, scenario: str | dict[str, Any]) -> DoubleIntegrator:
    """pinstt's double integrator at the task's start under a named (or given) scenario."""
    cfg = SCENARIOS[scenario] if isinstance(scenario, str) else scenario
    system = {"model": "double_integrator", "velocity_limit": 10.0,
              "acceleration_limit": task.u_max, "initial_state": task.x0.tolist(),
              "initial_velocity": [0.0, 0.0]}
    return from_config(system, cfg)


def rollout(task: Task, policy: Policy, scenario: str | dict[str, Any]) -> tuple[
        np.ndarray, np.ndarray, np.ndarray]:
    """Run ``policy`` on the plant for the task's horizon; (x (N, 2), u (N-1, 2), seconds (N-1,))."""
    plant = make_plant(task, scenario)
    steps = int(round(task.horizon / task.dt))
    xs = np.empty((steps + 1, 2))
    us = np.empty((steps, 2))
    secs = np.empty(steps)
    xs[0] = plant.x[0]
    for k in range(steps):
        t = k * task.dt
        start = time.perf_counter()
        u = np.asarray(policy(t, plant.x[0].copy(), plant.v[0].copy()), dtype=float)
        secs[k] = time.perf_counter() - start
        us[k] = u
        plant.step(u[None, :], task.dt, t)
        xs[k + 1] = plant.x[0]
    return xs, us, secs


def result_from_rollout(method: str, task: Task, scenario: str, offline_s: float,
                        xs: np.ndarray, us: np.ndarray, secs: np.ndarray, note: str = "",
                        extra_online_s: float = 0.0, **extra: Any) -> BaselineResult:
    """A :class:`BaselineResult` with the trajectory checked by pinstt's robustness."""
    rho = task.robustness(xs)
    online = float(np.sum(secs)) + extra_online_s
    return BaselineResult(method, task.name, scenario, float(offline_s), online, xs, us, rho,
                          bool(rho > 0.0), online / max(1, len(secs)), note, dict(extra))


def saturate(u: np.ndarray, u_max: float) -> np.ndarray:
    """Clip each axis of u to [-u_max, u_max] (the actuator's limit)."""
    return np.clip(u, -u_max, u_max)


@dataclass
class PDTracker:
    """Saturated PD tracking of a reference (x_ref, v_ref, u_ff) sampled at ``dt``; a standard tracker.

    x_ref, v_ref: (N, 2); u_ff: (N-1, 2) feed-forward (the reference's own input).
    """

    x_ref: np.ndarray
    v_ref: np.ndarray
    u_ff: np.ndarray
    dt: float
    u_max: float
    kp: float = 4.0
    kd: float = 4.0

    def __call__(self, t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """u = sat(u_ff + kp (x_ref - x) + kd (v_ref - v))."""
        k = min(int(round(t / self.dt)), len(self.u_ff) - 1)
        u = self.u_ff[k] + self.kp * (self.x_ref[k] - x) + self.kd * (self.v_ref[k] - v)
        return saturate(u, self.u_max)


def open_loop(u_ff: np.ndarray, dt: float) -> Policy:
    """Replay inputs u_ff (N-1, 2) sampled at ``dt``, ignoring the state."""
    def policy(t: float, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u_ff[min(int(round(t / dt)), len(u_ff) - 1)]
    return policy


def fine_reference(x0: np.ndarray, v0: np.ndarray, u_coarse: np.ndarray, coarse_dt: float,
                   dt: float, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold states of a plan's coarse inputs at the fine step.

    u_coarse: (K, 2) inputs held for ``coarse_dt`` each; returns x (steps+1, 2), v, u (steps, 2).
    """
    per = int(round(coarse_dt / dt))
    idx = np.minimum(np.arange(steps) // per, len(u_coarse) - 1)
    u = u_coarse[idx]
    x = np.empty((steps + 1, 2))
    v = np.empty((steps + 1, 2))
    x[0], v[0] = x0, v0
    for k in range(steps):
        x[k + 1] = x[k] + v[k] * dt + 0.5 * dt * dt * u[k]
        v[k + 1] = v[k] + u[k] * dt
    return x, v, u
