"""The planner: try segment counts and robustness floors within a time budget, check the result.

A plan is returned only if pinstt's own robustness of the sampled, timed plan is positive. The
task is reported infeasible (exit 3) only with a proof: the reachability bound at the robot's
velocity limit (:func:`refuse_if_unreachable`). An encoding HiGHS proves infeasible is not one
(it restricts the paths: rest at every knot, few segments, polytopes), so it is "no plan found"
(exit 6), as a time-out is.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from pinstt.config import CaseConfig
from pinstt.errors import InfeasibleError, PlanNotFoundError
from pinstt.plan import timing
from pinstt.plan.encoding import Encoding, Problem, count
from pinstt.plan.geometry import Atoms
from pinstt.plan.nnf import to_nnf
from pinstt.plan.problem import (acceleration_limits, check_step, default_floor, flat_limit,
                                 initial_point, speed_limits, workspace_box)
from pinstt.plan.settings import plan_settings
from pinstt.stl import ir
from pinstt.stl.semantics import robustness
from pinstt.tube.reach import reach_upper_bound

#: the lower floor (a fraction of the default or declared one) tried at the largest counts
LOW_FLOOR = 0.25


def schedule(segments: list[int]) -> list[tuple[int, float]]:
    """(segment count, floor factor) in the order tried: every count at the full floor, then
    the two largest counts at LOW_FLOOR times it."""
    return [(k, 1.0) for k in segments] + [(k, LOW_FLOOR) for k in segments[-2:]]


@dataclass
class Attempt:
    """One MILP solve."""

    segments: int
    floor: float
    status: str            # feasible, infeasible, unknown (time limit), rejected (check failed)
    seconds: float
    size: dict[str, int]
    robustness: float | None = None


@dataclass
class PlanResult:
    """A checked plan: knots, the sampled timed path, its robustness and limits."""

    knot_times: np.ndarray      # (K+1,)
    knots: np.ndarray           # (K+1, dim)
    t: np.ndarray               # (N,) at step dt
    x: np.ndarray               # (N, dim)
    v: np.ndarray
    dt: float
    robustness: float           # pinstt's robustness of the sampled plan at t = 0
    floor: float
    kappa: float
    vmax: np.ndarray
    amax: np.ndarray
    peak_velocity: np.ndarray
    peak_acceleration: np.ndarray
    seconds: float
    attempts: list[Attempt] = field(default_factory=list)

    @property
    def segments(self) -> int:
        """Number of segments after the start point (moving or still)."""
        return len(self.knot_times) - 1


def build_problem(spec: ir.Spec, case: CaseConfig, settings: dict[str, Any],
                  floor: float, delta: float) -> Problem:
    """The encoding's input for ``case`` with robustness floor ``floor``."""
    x0 = initial_point(spec, case)
    vmax, speed = speed_limits(spec, case, settings)
    amax = acceleration_limits(spec, case)
    lo, hi = workspace_box(spec, case, x0, vmax)
    return Problem(to_nnf(spec.formula), Atoms(spec.layout), float(spec.horizon), x0, vmax, amax,
                   lo, hi, float(floor), delta, speed, spec.layout.agent_dim)


def check(spec: ir.Spec, problem: Problem, times: np.ndarray, points: np.ndarray,
          dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Sample the timed plan at step dt; its samples, velocities and pinstt robustness."""
    n = int(round(spec.horizon / dt)) + 1
    t = np.arange(n) * dt
    x, v, _ = timing.sample(times, points, problem.kappa, t)
    return t, x, v, float(robustness(spec, x, dt))


def refuse_if_unreachable(spec: ir.Spec, case: CaseConfig, dt: float) -> None:
    """Raise InfeasibleError (a proof) when no signal within the robot's velocity limit can
    satisfy the task: each agent's speed is at most the 2-norm of its per-axis limits, so it
    stays within that speed times t of x0 (:mod:`pinstt.tube.reach`)."""
    if case.system["model"] == "franka":  # its velocity limit is in joint space, not the signal's
        return
    layout = spec.layout
    vmax = flat_limit(case.system.get("velocity_limit"), layout, "system.velocity_limit", case)
    speeds = np.linalg.norm(vmax.reshape(layout.n_agents, layout.agent_dim), axis=1)
    t = np.arange(int(round(spec.horizon / dt)) + 1) * dt
    best = reach_upper_bound(spec, initial_point(spec, case), speeds, t, dt)
    if best >= 0:
        return
    raise InfeasibleError(
        "infeasible: specification cannot be achieved within the declared limits (proof: the "
        "reachability bound at system.velocity_limit): no signal that starts at the initial "
        f"state and whose agents move at most {float(speeds.max()):.4g} m/s can satisfy it (its "
        f"robustness is at most {best:+.4f}). Move the targets, widen the time windows, or raise "
        "system.velocity_limit.")


def plan(spec: ir.Spec, case: CaseConfig, *, overrides: dict[str, Any] | None = None,
         progress: Callable[[str], None] | None = None) -> PlanResult:
    """Find a plan for ``spec`` under ``case``'s limits, or raise (see the module doc)."""
    settings = plan_settings(case, overrides)
    start = time.perf_counter()
    limit = float(settings["time_limit"])
    floor0 = float(settings["robustness_floor"] or default_floor(spec))
    dt = check_step(spec)
    refuse_if_unreachable(spec, case, dt)
    attempts: list[Attempt] = []
    timed_out = False
    for segments, step in schedule(settings["segments"]):
        left = limit - (time.perf_counter() - start)
        if left <= 0:
            timed_out = True
            break
        problem = build_problem(spec, case, settings, floor0 * step, 2 * dt)
        enc = Encoding(problem, segments)
        size = count(enc)
        sol = enc.m.solve(left, threads=int(settings["threads"]), seed=int(settings["seed"]))
        attempt = Attempt(segments, problem.rho, sol.status, sol.seconds, size)
        attempts.append(attempt)
        if progress:
            progress(f"{segments} segments, floor {problem.rho:.4g}: {sol.status} "
                     f"({sol.seconds:.2f} s, {size['binaries']} binaries)")
        if sol.status == "unknown":
            timed_out = True
            break
        if sol.status != "feasible":
            continue
        times, points = enc.knots(sol.values)
        t, x, v, rho = check(spec, problem, times, points, dt)
        attempt.robustness = rho
        if rho <= 0:
            attempt.status = "rejected"
            continue
        vel, acc = timing.peak_rates(times, points, problem.kappa)
        return PlanResult(times, points, t, x, v, dt, rho, problem.rho, problem.kappa,
                          problem.vmax, problem.amax, vel, acc,
                          time.perf_counter() - start, attempts)
    elapsed = time.perf_counter() - start
    tried = ", ".join(f"{a.segments} segments at floor {a.floor:.3g}: {a.status}" for a in attempts)
    if not timed_out and attempts and all(a.status == "infeasible" for a in attempts):
        most = max(a.segments for a in attempts)
        error = PlanNotFoundError(
            f"no plan found: the planner's encoding is infeasible with every segment count tried "
            f"(up to {most} segments, robustness floor down to "
            f"{min(a.floor for a in attempts):.3g}); HiGHS proved it for this encoding (rest at "
            "every knot, per-axis limits, polytope approximations), which is not a proof that "
            "the task itself is infeasible. Try more plan.segments, a lower "
            "plan.robustness_floor, or give training.warm_start waypoints")
    else:
        error = PlanNotFoundError(f"no plan found within {limit:g} s ({elapsed:.1f} s spent; "
                                  f"tried {tried or 'nothing'}); raise plan.time_limit, change "
                                  "plan.segments or give training.warm_start waypoints")
    error.attempts = attempts  # type: ignore[attr-defined]
    raise error
