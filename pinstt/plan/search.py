"""The planner: try encodings, sizes and robustness floors within a time budget, check the result.

First the rest-to-rest encoding (pinstt.plan.encoding: few free-time segments, a stop at every
knot; fast when the task allows stops), with segment counts that grow with the task
(:func:`segment_counts`), on at most REST_SHARE of the time limit; then the smooth encoding
(pinstt.plan.spline: a C1 spline on a fixed grid that never has to stop), coarse grid first.
A plan is returned only if pinstt's own robustness of the sampled, timed plan is positive. The
task is reported infeasible (exit 3) only with a proof: the reachability bound at the robot's
velocity limit (:func:`refuse_if_unreachable`). An encoding HiGHS proves infeasible is not one
(each restricts the paths: stops or a fixed grid, polytopes), so it is "no plan found" (exit 6),
as a time-out is.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from pinstt.case.config import CaseConfig
from pinstt.case.robots import robot
from pinstt.certify.reach import reach_upper_bound
from pinstt.errors import InfeasibleError, PlanNotFoundError
from pinstt.plan import nnf, timing, windows
from pinstt.plan.encoding import Encoding, Problem, count
from pinstt.plan.geometry import Atoms
from pinstt.plan.nnf import to_nnf
from pinstt.plan.problem import (PLAN_ACCEL_SHARE, SMOOTH_ACCEL_SHARE, acceleration_limits,
                                 check_step, default_floor, flat_limit, initial_point,
                                 speed_limits, workspace_box)
from pinstt.plan.settings import DEFAULT_SEGMENTS, plan_settings
from pinstt.plan.spline import SplineEncoding, piece_counts, spline_peaks, spline_sample
from pinstt.stl import ir
from pinstt.stl.semantics import robustness

#: the lower floor (a fraction of the default or declared one) tried at the largest counts
LOW_FLOOR = 0.25


#: share of the time limit the rest-to-rest encoding may use before the smooth one is tried
REST_SHARE = 0.35
#: ... and one of its solves at most this share (when it works, it is quick)
REST_SOLVE = 0.15
#: rest-to-rest segment counts beyond the settings' list grow by this factor ...
GROWTH = 1.35


def _witnesses(f: ir.Formula) -> int:
    """Eventually and until operators in ``f`` (each asks for a visit somewhere)."""
    own = 1 if isinstance(f, (ir.Eventually, ir.Until)) else 0
    return own + sum(_witnesses(c) for c in ir.children(f))


def recurrent(f: ir.Formula, inside_always: bool = False) -> bool:
    """Whether ``f`` has an eventually or until inside an always (``G F``: a visit that
    recurs)."""
    if inside_always and isinstance(f, (ir.Eventually, ir.Until)):
        return True
    below = inside_always or isinstance(f, ir.Always)
    return any(recurrent(c, below) for c in ir.children(f))


#: the rest-to-rest encoding is not extended past this many segments (the smooth one follows)
MOST_SEGMENTS = 40


def segment_counts(spec: ir.Spec, listed: list[int]) -> list[int]:
    """The rest-to-rest segment counts tried: the list, extended (by GROWTH, at most to
    MOST_SEGMENTS) up to two segments per eventually and until of the formula and one more,
    so a task with many visits (a long tour) is not cut off at the list's end."""
    need = min(2 * _witnesses(spec.formula) + 1, MOST_SEGMENTS)
    counts = list(listed)
    while counts[-1] < need:
        counts.append(min(need, max(counts[-1] + 1, int(round(counts[-1] * GROWTH)))))
    return counts


def schedule(segments: list[int]) -> list[tuple[int, float]]:
    """(segment count, floor factor) in the order tried: every count at the full floor, then
    the two largest counts at LOW_FLOOR times it."""
    return [(k, 1.0) for k in segments] + [(k, LOW_FLOOR) for k in segments[-2:]]


def smooth_schedule(pieces: list[int]) -> list[tuple[int, float]]:
    """(piece count, floor factor) of the smooth encoding: each grid at the full floor, the
    finest also at LOW_FLOOR times it."""
    return [(n, 1.0) for n in pieces] + [(pieces[-1], LOW_FLOOR)]


@dataclass
class Attempt:
    """One MILP solve."""

    segments: int
    floor: float
    status: str            # feasible, infeasible, unknown (time limit), rejected (check failed)
    seconds: float
    size: dict[str, int]
    robustness: float | None = None
    encoding: str = "rest"  # rest (pinstt.plan.encoding) or smooth (pinstt.plan.spline)
    window: tuple[float, float] | None = None  # a window of a windowed plan (pinstt.plan.windows)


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
    encoding: str = "rest"

    @property
    def segments(self) -> int:
        """Number of segments after the start point (moving or still)."""
        return len(self.knot_times) - 1


def build_problem(spec: ir.Spec, case: CaseConfig, settings: dict[str, Any],
                  floor: float, delta: float, smooth: bool = False) -> Problem:
    """The encoding's input for ``case`` with robustness floor ``floor`` (``smooth``: for the
    smooth encoding, with its acceleration share)."""
    x0 = initial_point(spec, case)
    vmax, speed = speed_limits(spec, case, settings)
    amax = acceleration_limits(spec, case, SMOOTH_ACCEL_SHARE if smooth else PLAN_ACCEL_SHARE)
    lo, hi = workspace_box(spec, case, x0, vmax)
    return Problem(to_nnf(spec.formula), Atoms(spec.layout), float(spec.horizon), x0, vmax, amax,
                   lo, hi, float(floor), delta, speed, spec.layout.agent_dim)


def check(spec: ir.Spec, problem: Problem, times: np.ndarray, points: np.ndarray,
          dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Sample the timed rest-to-rest plan at step dt; its samples, velocities and pinstt
    robustness."""
    n = int(round(spec.horizon / dt)) + 1
    t = np.arange(n) * dt
    x, v, _ = timing.sample(times, points, problem.kappa, t)
    return t, x, v, float(robustness(spec, x, dt))


def check_smooth(spec: ir.Spec, P: np.ndarray, piece: float,
                 dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The same for a smooth plan (spline control points ``P``, pieces of ``piece`` s)."""
    n = int(round(spec.horizon / dt)) + 1
    t = np.arange(n) * dt
    x, v, _ = spline_sample(P, piece, t)
    return t, x, v, float(robustness(spec, x, dt))


def refuse_if_unreachable(spec: ir.Spec, case: CaseConfig, dt: float) -> None:
    """Raise InfeasibleError (a proof) when no signal within the robot's velocity limit can
    satisfy the task: each agent's speed is at most the 2-norm of its per-axis limits, so it
    stays within that speed times t of x0 (:mod:`pinstt.tube.reach`)."""
    if not robot(case.system["model"]).point_mass:  # its velocity limit is not the signal's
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


#: share of the time limit a windowed plan may use (after the whole-horizon rest-to-rest
#: encoding's share, before the smooth encoding)
WINDOW_SHARE = 0.3


def _nnf_witnesses(node: nnf.Node) -> int:
    """Eventually and until operators of an NNF formula."""
    own = 1 if isinstance(node, (nnf.EventuallyN, nnf.UntilN)) else 0
    if isinstance(node, (nnf.AndN, nnf.OrN)):
        return own + sum(_nnf_witnesses(a) for a in node.args)
    if isinstance(node, (nnf.EventuallyN, nnf.AlwaysN)):
        return own + _nnf_witnesses(node.arg)
    if isinstance(node, nnf.UntilN):
        return own + _nnf_witnesses(node.lhs) + _nnf_witnesses(node.rhs)
    return own


def plan_windows(spec: ir.Spec, case: CaseConfig, settings: dict[str, Any], floor: float,
                 dt: float, attempts: list[Attempt],
                 progress: Callable[[str], None] | None) -> PlanResult | None:
    """A plan chained window by window (pinstt.plan.windows) when the formula splits into at
    least MIN_WINDOWS windows: each window's sub-task by the rest-to-rest encoding from where
    the last one ended, within WINDOW_SHARE of the time limit; None when the formula does not
    split, a window finds no plan, or the chained plan fails the sampled check."""
    start = time.perf_counter()
    base = build_problem(spec, case, settings, floor, 2 * dt)
    parts = windows.split(base.formula, base.horizon)
    if len(parts) < windows.MIN_WINDOWS:
        return None
    limit = float(settings["time_limit"])
    times, points = [np.zeros(1)], [base.x0[None]]
    for w in parts:
        need = min(2 * _nnf_witnesses(w.formula) + 1, MOST_SEGMENTS)
        counts = [k for k in DEFAULT_SEGMENTS if k <= max(need, DEFAULT_SEGMENTS[0])]
        sub = replace(base, formula=w.formula, horizon=w.end - w.start, x0=points[-1][-1])
        found = None
        for k in counts:
            left = WINDOW_SHARE * limit - (time.perf_counter() - start)
            if left <= 0:
                return None
            enc = Encoding(sub, k)
            sol = enc.m.solve(min(left, REST_SOLVE * limit), threads=int(settings["threads"]),
                              seed=int(settings["seed"]))
            attempts.append(Attempt(k, sub.rho, sol.status, sol.seconds, count(enc),
                                    window=(w.start, w.end)))
            if progress:
                progress(f"window [{w.start:g}, {w.end:g}] s, {k} segments: {sol.status} "
                         f"({sol.seconds:.2f} s)")
            if sol.status == "feasible":
                left = WINDOW_SHARE * limit - (time.perf_counter() - start)
                found = enc.knots(enc.slowest(sol.values, max(0.1, min(left, REST_SOLVE * limit))))
                break
        if found is None:
            return None
        times.append(found[0][1:] + w.start)
        points.append(found[1][1:])
    knot_times, knots = np.concatenate(times), np.concatenate(points)
    knot_times[-1] = base.horizon
    t, x, v, rho = check(spec, base, knot_times, knots, dt)
    if rho <= 0:
        return None
    vel, acc = timing.peak_rates(knot_times, knots, base.kappa)
    return PlanResult(knot_times, knots, t, x, v, dt, rho, base.rho, base.kappa, base.vmax,
                      base.amax, vel, acc, time.perf_counter() - start, attempts, "rest")


def planned_tries(spec: ir.Spec, case: CaseConfig,
                  overrides: dict[str, Any] | None = None) -> int:
    """How many solves :func:`plan` may make (for a progress bar; it stops at the first plan)."""
    settings = plan_settings(case, overrides)
    listed = settings["segments"]
    rest = segment_counts(spec, listed) if listed == DEFAULT_SEGMENTS else listed
    n = len(schedule(rest))
    if listed == DEFAULT_SEGMENTS and settings["pieces"] is None:
        parts = windows.split(to_nnf(spec.formula), float(spec.horizon))
        n += len(parts) if len(parts) >= windows.MIN_WINDOWS else 0
    if settings["pieces"] != [0]:
        floor = float(settings["robustness_floor"] or default_floor(spec))
        pieces = settings["pieces"] or piece_counts(
            build_problem(spec, case, settings, floor, 2 * check_step(spec), smooth=True))
        n += len(smooth_schedule(pieces))
    return n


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
    base = build_problem(spec, case, settings, floor0, 2 * dt, smooth=True)
    listed = settings["segments"]
    rest = segment_counts(spec, listed) if listed == DEFAULT_SEGMENTS else listed
    pieces = settings["pieces"] or piece_counts(base)
    smooth = bool(pieces) and settings["pieces"] != [0]
    tries = [("rest", k, f) for k, f in schedule(rest)]
    if smooth:
        smooth_tries = [("smooth", n, f) for n, f in smooth_schedule(pieces)]
        # a recurrence would stop the rest-to-rest path in every loop: the smooth one first
        tries = smooth_tries + tries if recurrent(spec.formula) else tries + smooth_tries
    if listed == DEFAULT_SEGMENTS and settings["pieces"] is None:
        # after the whole-horizon rest-to-rest encoding: window by window (a long tour)
        last_rest = max(i for i, tr in enumerate(tries) if tr[0] == "rest")
        tries.insert(last_rest + 1, ("windows", 0, 1.0))
    for kind, size_k, step in tries:
        if kind == "windows":
            chained = plan_windows(spec, case, settings, floor0, dt, attempts, progress)
            if chained is not None:
                return replace(chained, seconds=time.perf_counter() - start)
            continue
        elapsed = time.perf_counter() - start
        left = limit - elapsed
        if kind == "rest" and smooth and not recurrent(spec.formula):
            left = min(left, REST_SHARE * limit - elapsed, REST_SOLVE * limit)
            if left <= 0:
                continue   # the rest-to-rest share is spent: on to the smooth encoding
        if left <= 0:
            timed_out = True
            break
        problem = build_problem(spec, case, settings, floor0 * step, 2 * dt, kind == "smooth")
        enc: Encoding | SplineEncoding = (Encoding(problem, size_k) if kind == "rest"
                                          else SplineEncoding(problem, size_k))
        size = count(enc) if kind == "rest" else {"segments": size_k,
                                                   "variables": len(enc.m.lower),
                                                   "binaries": enc.m.n_binaries,
                                                   "rows": len(enc.m.row_lower)}
        sol = enc.m.solve(left, threads=int(settings["threads"]), seed=int(settings["seed"]))
        attempt = Attempt(size_k, problem.rho, sol.status, sol.seconds, size, encoding=kind)
        attempts.append(attempt)
        if progress:
            what = "segments" if kind == "rest" else "smooth pieces"
            progress(f"{size_k} {what}, floor {problem.rho:.4g}: {sol.status} "
                     f"({sol.seconds:.2f} s, {size['binaries']} binaries)")
        if sol.status == "unknown":
            if kind == "rest" and smooth and not recurrent(spec.formula):
                continue   # out of its share: the smooth encoding gets the rest
            timed_out = True
            break
        if sol.status != "feasible":
            continue
        if isinstance(enc, Encoding):
            left = limit - (time.perf_counter() - start)
            slow = enc.slowest(sol.values, max(0.5, min(left, 0.2 * limit)))
            times, points = enc.knots(slow)
            t, x, v, rho = check(spec, problem, times, points, dt)
            if rho <= 0 and slow is not sol.values:   # the sampled check decides: the first point
                times, points = enc.knots(sol.values)
                t, x, v, rho = check(spec, problem, times, points, dt)
            kappa = problem.kappa
            vel, acc = timing.peak_rates(times, points, kappa)
        else:
            left = limit - (time.perf_counter() - start)
            P = enc.control_points(enc.smoothest(sol.values, max(0.5, min(left, 0.2 * limit))))
            t, x, v, rho = check_smooth(spec, P, enc.D, dt)
            times = np.arange(enc.N + 1) * enc.D
            points = (P[:-1] + P[1:]) / 2
            kappa = enc.D
            vel, acc = spline_peaks(P, enc.D)
        attempt.robustness = rho
        if rho <= 0:
            attempt.status = "rejected"
            continue
        return PlanResult(times, points, t, x, v, dt, rho, problem.rho, kappa,
                          problem.vmax, problem.amax, vel, acc,
                          time.perf_counter() - start, attempts, kind)
    elapsed = time.perf_counter() - start
    tried = ", ".join(f"{a.segments} {'segments' if a.encoding == 'rest' else 'smooth pieces'} "
                      f"at floor {a.floor:.3g}: {a.status}" for a in attempts)
    if not timed_out and attempts and all(a.status == "infeasible" for a in attempts):
        most = max(a.segments for a in attempts)
        error = PlanNotFoundError(
            f"no plan found: the planner's encodings are infeasible with every size tried "
            f"(up to {most} segments or pieces, robustness floor down to "
            f"{min(a.floor for a in attempts):.3g}); HiGHS proved it for these encodings (rest "
            "at every knot, or a smooth path on a fixed grid, per-axis limits, polytope "
            "approximations), which is not a proof that the task itself is infeasible. Try a "
            "finer plan.pieces, a lower plan.robustness_floor, or give training.warm_start "
            "waypoints")
    else:
        error = PlanNotFoundError(f"no plan found within {limit:g} s ({elapsed:.1f} s spent; "
                                  f"tried {tried or 'nothing'}); raise plan.time_limit, change "
                                  "plan.pieces or give training.warm_start waypoints")
    error.attempts = attempts  # type: ignore[attr-defined]
    raise error
