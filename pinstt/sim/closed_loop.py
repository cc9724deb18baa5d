"""Closed-loop simulation of a plant driven through a tube, Monte Carlo over rollouts, and its log.

The tube depends on time only, so it is evaluated once, in one batched call, on the whole grid
``t_k = k dt`` (k = 0..steps); the loop then alternates controller and plant for all R rollouts
at once. Shapes below: T = steps + 1 samples, R rollouts, m signal axes, p input axes, K agents.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.errors import ConfigError, TrajectoryError
from pinstt.files.artifacts import make_meta, write_json
from pinstt.sim.mcap_log import (McapLog, scene_cube, scene_cylinder, scene_entity,
                                 scene_line_strip, scene_sphere)
from pinstt.sim.regions import region_primitives
from pinstt.control.loop import Controller, Plant, TubeSample

#: ``robustness_fn(trajectory (T, m), dt) -> rho``: the STL robustness of one rollout.
RobustnessFn = Callable[[np.ndarray, float], float]


def evaluate_tube(tube: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """(c (N, m), r (N,) or (N, K), dc, dr) from ``tube.evaluate(t)`` or ``tube(t)``, t (N,)."""
    fn = tube.evaluate if hasattr(tube, "evaluate") else tube
    if not callable(fn):
        raise TypeError("tube: expected a TubeModel or a callable t -> (c, r, dc, dr)")
    c, r, dc, dr = (np.asarray(a, dtype=float) for a in fn(t))
    n = t.shape[0]
    if c.ndim != 2 or c.shape[0] != n or dc.shape != c.shape:
        raise TrajectoryError(f"tube: centre and its derivative must be (N={n}, m), got "
                              f"{c.shape} and {dc.shape}")
    if r.shape[0] != n or r.ndim not in (1, 2) or dr.shape != r.shape:
        raise TrajectoryError(f"tube: radius and its derivative must be (N={n},) or (N, K), "
                              f"got {r.shape} and {dr.shape}")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r))):
        raise TrajectoryError("tube: non-finite centre or radius on the time grid")
    return c, r, dc, dr


def time_grid(t_final: float, dt: float) -> np.ndarray:
    """(steps + 1,) grid k dt; t_final must be a positive multiple of dt."""
    if not (dt > 0 and math.isfinite(dt)):
        raise ConfigError(f"dt: must be a positive number, got {dt!r}")
    if not (t_final > 0 and math.isfinite(t_final)):
        raise ConfigError(f"t_final: must be a positive number, got {t_final!r}")
    steps = int(round(t_final / dt))
    if steps < 1 or abs(steps * dt - t_final) > 1e-9 * max(1.0, t_final):
        raise ConfigError(f"t_final: {t_final} is not a multiple of dt = {dt}")
    return np.arange(steps + 1) * dt


def tube_margin(x: np.ndarray, c: np.ndarray, r: np.ndarray | float, groups: int) -> np.ndarray:
    """(R,) r - ||x_k - c_k|| of the worst agent k for x (R, m), c (m,): each agent in its own
    ball, of radius r (the certificate's per-agent balls) or its own of K radii."""
    d = x - c
    if np.ndim(r) == 0 and groups == 1:
        return r - np.sqrt(np.einsum("ij,ij->i", d, d))
    blocks = d.reshape(d.shape[0], groups, -1)
    return np.min(r - np.sqrt(np.einsum("rkj,rkj->rk", blocks, blocks)), axis=1)


@dataclass
class SimulationResult:
    """Everything one closed-loop run recorded (arrays (T, R, .) over the kept rollouts).

    t: (T,) grid. x: (T, R, m) positions of all rollouts. v, v_ref: (T, Rk, m) velocity and
    Stage I reference, u, e_v: (T, Rk, p) input and velocity error, for the first Rk kept
    rollouts. gamma: (T, p) funnel. c, dc: (T, m); r, dr: (T,) or (T, K) tube. agent_r: (T, K)
    radius each agent's Stage I used. margin: (T, R) tube margin r - ||x - c||.
    controller_ns: (T,) measured time of each batched controller call.
    robustness: (R,) STL robustness per rollout (None without a robustness_fn).
    extra: ``dq`` (T, Rk, joints), the joint speeds, when the plant measures them (the arm).
    """

    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    v_ref: np.ndarray
    u: np.ndarray
    e_v: np.ndarray
    gamma: np.ndarray
    c: np.ndarray
    r: np.ndarray
    dc: np.ndarray
    dr: np.ndarray
    agent_r: np.ndarray
    margin: np.ndarray
    controller_ns: np.ndarray
    input_limit: np.ndarray
    velocity_limit: np.ndarray
    groups: int
    dt: float
    plant: dict[str, Any]
    controller: dict[str, Any]
    summary: dict[str, Any]
    robustness: np.ndarray | None = None
    regions: Mapping[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def rollouts(self) -> int:
        """R, the number of simulated rollouts."""
        return int(self.x.shape[1])


def _stats_us(ns: np.ndarray) -> dict[str, float]:
    """Median and 99th percentile of per-step times, in microseconds."""
    return {"median": float(np.median(ns)) * 1e-3, "p99": float(np.percentile(ns, 99)) * 1e-3}


#: steps between two progress reports of :func:`simulate`
PROGRESS_EVERY = 50


def simulate(tube: Any, plant: Plant, controller: Controller, t_final: float, dt: float = 0.01,
             *, rollouts: int = 1, robustness_fn: RobustnessFn | None = None,
             keep_rollouts: int | None = None, a_r_bar: Any = None,
             time_single: bool = True,
             progress: Callable[[int, int], None] | None = None,
             reference: Any = None, substeps: int = 1,
             lipschitz: tuple[float, float] | None = None,
             float32_bound: float | None = None) -> SimulationResult:
    """Drive ``rollouts`` copies of ``plant`` through ``tube`` with ``controller`` for t_final s.

    Parameters
    ----------
    tube: a TubeModel (``evaluate(t) -> (c, r, dc, dr)``) or such a callable; evaluated once
        on the (T,) grid.
    plant: a Plant; it is reset to R = ``rollouts`` (each its own disturbance realisation).
    controller: the feedback law (e.g. ``plant.make_controller(cfg)``).
    t_final, dt: horizon and step (s); t_final must be a multiple of dt.
    robustness_fn: ``f(trajectory (T, m), dt) -> rho`` per rollout; rho > 0 counts as satisfied.
    keep_rollouts: how many rollouts keep full v, v_ref, u, e_v records (default all); x and
        the margin are kept for all (memory ~ T R m 8 bytes).
    a_r_bar: declared bound on |dv_r/dt| (reported beside the observed maximum).
    time_single: also time the controller's single-rollout fast path (``controller.single``,
        if it has one) on rollout 0 at every step, and check it agrees with the batched law.
    progress: ``f(steps done, steps in all)``, called every PROGRESS_EVERY steps and at the end.
    reference: the certified float64 tube (``t -> (c, r, dc, dr)``): with it the run is also
        checked over continuous time (:mod:`pinstt.sim.continuous`, ``substeps`` checks per
        step, the proven ``lipschitz`` = (L_c, L_r) between them, the float32 model against
        ``float32_bound``); the summary's ``continuous`` entry says how.
    """
    t = time_grid(t_final, dt)
    c, r, dc, dr = evaluate_tube(tube, t)
    if c.shape[1] != plant.signal_dim:
        raise TrajectoryError(f"tube: centre has {c.shape[1]} axes but the plant's signal has "
                              f"{plant.signal_dim}")
    n_t, m, p = t.shape[0], plant.signal_dim, plant.input_dim
    groups = int(getattr(controller, "groups", getattr(plant, "groups", 1)))
    if r.ndim == 2 and r.shape[1] != groups:
        raise TrajectoryError(f"tube: {r.shape[1]} radii per time but {groups} agents")
    plant.reset(rollouts)
    keep = rollouts if keep_rollouts is None else max(1, min(int(keep_rollouts), rollouts))
    taubar = np.asarray(plant.input_limit, dtype=float)
    vlim = np.asarray(plant.velocity_limit, dtype=float)
    radii_of = getattr(controller, "agent_radii", lambda rr: rr)

    x_all = np.empty((n_t, rollouts, m))
    v_k, vr_k = np.empty((n_t, keep, m)), np.empty((n_t, keep, m))
    u_k, ev_k = np.empty((n_t, keep, p)), np.empty((n_t, keep, p))
    gamma = np.empty((n_t, p))
    agent_r = np.empty((n_t, groups))
    margin = np.empty((n_t, rollouts))
    ctl_ns = np.empty(n_t, dtype=np.int64)
    single = getattr(controller, "single", None) if time_single and r.ndim == 1 else None
    single_ns = np.empty(n_t, dtype=np.int64) if single is not None else None
    single_err = 0.0
    # running reductions over all rollouts (R,)
    max_u_ratio = np.zeros(rollouts)
    u_violations = np.zeros(rollouts, dtype=np.int64)
    max_vel = np.zeros((rollouts, vlim.shape[0]))
    max_speed = np.zeros(rollouts)
    funnel_ratio = np.zeros(rollouts)
    max_dvr = np.zeros(rollouts)
    prev_vr = None
    ev0_ratio = 0.0
    dq_k = None  # joint speeds (T, keep, joints) of a plant that measures them (the arm)
    perf = time.perf_counter_ns
    check = None
    if reference is not None:
        from pinstt.sim.continuous import ContinuousCheck

        check = ContinuousCheck(reference, t, substeps, groups, rollouts,
                                lipschitz or (0.0, 0.0), float32_bound, plant)
        check.float32_error(c, r, dc, dr)
    prev = None

    for k in range(n_t):
        meas = plant.measure()
        if check is not None and prev is not None:
            check.step(k - 1, plant, controller, prev.x, prev.v, meas.x, meas.v)
        prev = meas
        sample = TubeSample(float(t[k]), c[k], r[k] if r.ndim == 2 else float(r[k]), dc[k],
                            dr[k] if dr.ndim == 2 else float(dr[k]))
        t0 = perf()
        out = controller(sample, meas)
        ctl_ns[k] = perf() - t0
        if single_ns is not None:
            xs, vs, cs = meas.x[0].tolist(), meas.v[0].tolist(), c[k].tolist()
            t0 = perf()
            tau1 = single(sample.t, xs, vs, cs, sample.r, dc[k].tolist(), float(dr[k]))
            single_ns[k] = perf() - t0
            single_err = max(single_err, float(np.max(np.abs(np.asarray(tau1) - out.u[0]))))
        x_all[k] = meas.x
        v_k[k], vr_k[k], u_k[k], ev_k[k] = meas.v[:keep], out.v_ref[:keep], out.u[:keep], \
            out.e_v[:keep]
        gamma[k] = out.gamma
        agent_r[k] = radii_of(sample.r)
        margin[k] = tube_margin(meas.x, c[k], sample.r, groups)
        ratio = np.abs(out.u) / taubar
        np.maximum(max_u_ratio, ratio.max(axis=1), out=max_u_ratio)
        u_violations += np.any(ratio > 1.0 + 1e-12, axis=1)
        vel = meas.extra.get("dq", meas.v)
        if "dq" in meas.extra:
            if dq_k is None:
                dq_k = np.empty((n_t, keep, vel.shape[1]))
            dq_k[k] = vel[:keep]
        np.maximum(max_vel, np.abs(vel), out=max_vel)
        np.maximum(max_speed, np.linalg.norm(meas.v, axis=1), out=max_speed)
        e_ratio = np.max(np.abs(out.e_v) / out.gamma, axis=1)
        np.maximum(funnel_ratio, e_ratio, out=funnel_ratio)
        if k == 0:
            ev0_ratio = float(np.max(e_ratio))
        else:
            np.maximum(max_dvr, np.max(np.abs(out.v_ref - prev_vr), axis=1) / dt, out=max_dvr)
        prev_vr = out.v_ref
        if k + 1 < n_t:
            plant.step(out.u, dt, float(t[k]), sample)
        if progress is not None and ((k + 1) % PROGRESS_EVERY == 0 or k + 1 == n_t):
            progress(k + 1, n_t)

    rho = None
    if robustness_fn is not None:
        rho = np.array([float(robustness_fn(x_all[:, i, :], dt)) for i in range(rollouts)])
    min_margin_r = margin.min(axis=0)
    summary: dict[str, Any] = {
        "rollouts": rollouts, "steps": n_t - 1, "dt": dt, "t_final": float(t[-1]),
        "initial": {"inside_tube": bool(np.all(margin[0] > 0)),
                    "min_margin": float(margin[0].min()),
                    "max_abs_e_v_over_p_v": ev0_ratio,
                    "e_v_within_p_v": bool(ev0_ratio < 1.0)},
        "tube": {"min_margin": float(min_margin_r.min()),
                 "min_margin_per_rollout": min_margin_r.tolist(),
                 "exits": int(np.sum(min_margin_r < 0)),
                 "exit_samples": int(np.sum(margin < 0)),
                 "min_radius": float(r.min()),
                 "max_center_rate": float(np.linalg.norm(dc, axis=1).max()),
                 "max_radius_rate": float(np.abs(dr).max())},
        "input": {"limit": taubar.tolist(), "max_abs_over_limit": float(max_u_ratio.max()),
                  "violations": int(u_violations.sum()),
                  "rollouts_with_violations": int(np.sum(u_violations > 0))},
        "velocity": {"limit": vlim.tolist(), "max_abs": max_vel.max(axis=0).tolist(),
                     "max_abs_over_limit": float((max_vel / vlim).max()),
                     "max_speed": float(max_speed.max())},
        "funnel": {"max_abs_e_v_over_gamma": float(funnel_ratio.max()),
                   "rollouts_outside": int(np.sum(funnel_ratio >= 1.0)),
                   # a zero-order hold moves v by up to taubar dt per step: funnel widths far
                   # below this cannot be held in discrete time, whatever the continuous proof
                   "sampling_floor": (taubar * dt).tolist()},
        "reference": {"max_abs_dv_r_dt": float(max_dvr.max()),
                      "a_r_bar": None if a_r_bar is None else np.atleast_1d(
                          np.asarray(a_r_bar, dtype=float)).tolist()},
        "timing": {"batched_step_us": _stats_us(ctl_ns),
                   "per_rollout_step_us": float(np.median(ctl_ns)) * 1e-3 / rollouts,
                   "single_rollout_step_us": None if single_ns is None else _stats_us(single_ns),
                   "single_vs_batched_max_abs_diff": None if single_ns is None else single_err},
        "continuous": None if check is None else check.summary(),
        "stl": None if rho is None else {
            "robustness": rho.tolist(), "satisfied": (rho > 0).tolist(),
            "satisfied_count": int(np.sum(rho > 0)), "unsatisfied": int(np.sum(rho <= 0)),
            "min_robustness": float(rho.min())},
    }
    if a_r_bar is not None:
        summary["reference"]["exceeds_a_r_bar"] = bool(
            np.any(max_dvr.max() > np.asarray(a_r_bar, dtype=float)))
    describe = getattr(controller, "describe", None)
    return SimulationResult(t, x_all, v_k, vr_k, u_k, ev_k, gamma, c, r, dc, dr, agent_r, margin,
                            ctl_ns, taubar, vlim, groups, dt, plant.describe(),
                            describe() if callable(describe) else {}, summary, rho,
                            extra={} if dq_k is None else {"dq": dq_k})


# ----------------------------------------------------------------------------------------
# Logging a run


def _region_scene(prims: list[dict[str, Any]], height: float) -> list[dict[str, Any]]:
    """SceneEntities for plain region dicts (half-spaces are not drawn)."""
    out = []
    for i, prim in enumerate(prims):
        color, centre = prim["color"], prim.get("center", [])
        kw: dict[str, Any] = {}
        if prim["shape"] == "ball":
            kw["spheres"] = [scene_sphere(centre, 2 * prim["radius"], color)]
        elif prim["shape"] == "box":
            kw["cubes"] = [scene_cube(centre, [2 * h for h in prim["half"]], color)]
        elif prim["shape"] == "cylinder" and prim.get("axis", 2) == 2:
            kw["cylinders"] = [scene_cylinder(list(centre) + [height / 2], 2 * prim["radius"],
                                              height, color)]
        else:
            continue
        out.append(scene_entity(f"region/{prim['name']}/{i}", 0.0, **kw,
                                metadata={"name": prim["name"], "role": prim["role"]}))
    return out


def write_simulation_log(result: SimulationResult, path: str | os.PathLike[str], *,
                         regions: Mapping[str, Any] | None = None,
                         roles: Mapping[str, str] | None = None,
                         inputs: Mapping[str, str | os.PathLike[str]] | None = None,
                         seed: int | None = None, log_rollouts: int = 10,
                         scene_hz: float = 10.0, extra_meta: Mapping[str, Any] | None = None
                         ) -> tuple[Path, Path]:
    """Write the run to ``path`` (MCAP) and its summary to ``path`` with suffix ``.json``.

    Topics (per time step): ``/state`` x, v, v_ref (and the joint speeds dq of an arm);
    ``/control`` u and its limit; ``/funnel``
    gamma_v and e_v; ``/tube`` c, r, dc, dr; ``/margin`` every rollout's margin; ``/scene``
    (foxglove.SceneUpdate at ``scene_hz``): regions, tube balls, trajectory segments. Per-rollout
    arrays hold the first ``log_rollouts`` kept rollouts. ``regions`` ({name: shape}, default
    ``result.regions``) with their ``roles`` ({name: role}, from the formula) and the run's limits
    go into the MCAP metadata, which ``plot_run`` reads.
    ``inputs`` ({name: file}) are hashed into both metadata records.
    """
    path = Path(path)
    inputs = dict(inputs or {})
    prims = region_primitives(regions if regions is not None else result.regions, roles)
    n_log = max(1, min(log_rollouts, result.v.shape[1]))
    groups, m = result.groups, result.x.shape[2]
    run = {"signal_dim": m, "input_dim": result.u.shape[2], "agents": groups,
           "dt": result.dt, "t_final": float(result.t[-1]), "rollouts": result.rollouts,
           "logged_rollouts": n_log, "input_limit": result.input_limit.tolist(),
           "velocity_limit": result.velocity_limit.tolist(), "plant": result.plant,
           "controller": result.controller, "regions": prims, **dict(extra_meta or {})}
    meta = make_meta("log", inputs, seed=seed, stage="simulate", **run)
    block = m // groups
    scene_every = max(1, int(round(1.0 / (scene_hz * result.dt))))
    height = float(result.x[..., 2].max()) + 1.0 if block >= 3 else 1.0
    dq = result.extra.get("dq")
    with McapLog(path, metadata=meta) as log:
        if block <= 3 and prims:
            log.write_scene_update("/scene", 0.0, _region_scene(prims, height))
        last = 0
        for k, tk in enumerate(result.t):
            state = {"t": tk, "x": result.x[k, :n_log], "v": result.v[k, :n_log],
                     "v_ref": result.v_ref[k, :n_log]}
            if dq is not None:
                state["dq"] = dq[k, :n_log]
            log.write("/state", tk, state)
            log.write("/control", tk, {"t": tk, "u": result.u[k, :n_log],
                                       "limit": result.input_limit})
            log.write("/funnel", tk, {"t": tk, "gamma": result.gamma[k],
                                      "e_v": result.e_v[k, :n_log]})
            log.write("/tube", tk, {"t": tk, "c": result.c[k], "r": result.r[k],
                                    "dc": result.dc[k], "dr": result.dr[k],
                                    "agent_r": result.agent_r[k]})
            log.write("/margin", tk, {"t": tk, "min": float(result.margin[k].min()),
                                      "margin": result.margin[k]})
            if block <= 3 and (k % scene_every == 0 or k == len(result.t) - 1):
                ents = []
                for g in range(groups):
                    sl = slice(g * block, (g + 1) * block)
                    ents.append(scene_entity(f"tube/{g}", tk, spheres=[scene_sphere(
                        result.c[k, sl], 2 * result.agent_r[k, g], (0.3, 0.5, 1.0, 0.25))]))
                    if k > last:
                        for i in range(n_log):
                            ents.append(scene_entity(f"trajectory/{g}/{i}/{k}", tk, lines=[
                                scene_line_strip(result.x[last:k + 1, i, sl],
                                                 (0.9, 0.3, 0.1, 1.0))]))
                log.write_scene_update("/scene", tk, ents)
                last = k
    summary_path = path.with_suffix(".json")
    write_json(summary_path, {"meta": make_meta("simulation", inputs, seed=seed, log=path.name,
                                                **{k: v for k, v in run.items()
                                                   if k not in ("regions",)}),
                              "summary": result.summary})
    return path, summary_path
