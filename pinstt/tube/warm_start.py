"""Warm start of the tube network: fit the centre to a declared path first.

Tasks with long horizons, obstacles between the targets or premises that must be avoided
(``G (A -> F B)``: every touch of A creates an obligation) have many local minima in which the
robustness gradient of a tube starting at x0 gets stuck. The case settings may therefore
give a path of timed waypoints through the regions in task order,

```yaml
training:
  warm_start:
    epochs: 3000           # Adam steps of the fit (default 3000)
    learning_rate: 0.01    # of the fit (default training.learning_rate)
    timescale: 2           # optional: first layer re-initialised as steps of 2-20 s
    radius: 0.04           # radius the fit aims for (default 1.5 tube.r_min)
    waypoints:
      - {t: 0, at: S}                     # a region name: its centre
      - {t: 30, at: [0.9, 1.35]}          # a point (one agent's components, or the flat signal)
      - {t: 70, at: T1, hold: 2}          # stay there for 2 s
      - {t: 90, at: [[0, 0], [1, 1]]}     # agents: one point (or region name) per agent
      - {t: 99, formation: {centre: [3.5, 3.5], scale: 0.6}}   # agents: x0's shape about
                                          # its centroid, scaled, moved to centre
```

or ``warm_start: plan``: the path found by ``pinstt plan`` (plan.npz, passed to ``pinstt train
--plan``), with the radius set from the plan's robustness margin (:func:`plan_radius`);

and the network is first fitted (least squares on a grid at least as fine as the collocation
grid) to the C1 cubic Hermite path through them — zero velocity at the first and last
waypoint, at a held one and at one marked ``stop: true``, Catmull-Rom tangents elsewhere —
with c(0) pinned to x0 and the radius fitted to a constant. Training then starts from that
network (with a small learning rate: Adam's first steps move every weight by about the
learning rate, enough to undo a fit). The path is only an initial guess: it need not satisfy
the task, nothing about it is trusted, and the verifier checks the trained tube against the
full formula as always.

Hook (in :func:`pinstt.tube.train.train`, right after the network is built, before the
optimizer is made; time it with the training if wanted)::

    net = build_network(spec, case).to(dtype)
    if settings.get("warm_start"):
        from pinstt.tube.warm_start import warm_start
        warm_start(net, spec, case, coll, stream=stream if progress else None)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from pinstt.case.config import CaseConfig
from pinstt.case.defaults import COLD_LEARNING_RATE
from pinstt.certify.collocation import Collocation
from pinstt.errors import ConfigError
from pinstt.stl import ir
from pinstt.tube.network import TubeNet
from pinstt.tube.optim import Adam, CosineAnnealing
from pinstt.tube.waypoints import Waypoint, parse_waypoints, resolve_point  # noqa: F401
from pinstt.util.progress import Progress

DEFAULT_EPOCHS = 3000
#: epochs of the fit to a plan: a few straight segments at bounded acceleration fit quickly, and
#: training corrects what the fit leaves (benchmarks/new_tasks.py measures the result)
PLAN_EPOCHS = 1000
#: the quick fit to a plan (train's first attempt): the head solved by least squares on smooth-step
#: features, then this many Adam steps at QUICK_LEARNING_RATE (the fastest total of fit and
#: training over the generated tasks of benchmarks/new_tasks.py: docs/benchmarks.md)
QUICK_EPOCHS, QUICK_LEARNING_RATE = 50, 0.01
#: hidden units a plan's corner asks for (from least-squares fits of a many-cornered plan at
#: two widths, docs/benchmarks.md)
UNITS_PER_CORNER = 2.5
#: margins of the plan's robustness a quick fit may stray before its attempt is given up
LOST_PLAN = 25.0
#: ridge of that least-squares solve, relative to the features' scale (keeps the head small, and
#: with it the tube's second derivative, which the tracking proof bounds)
QUICK_RIDGE = 1e-5
#: steps between the fit's checks of whether it already is a tube (train's ``done``); a check
#: costs one evaluation of the exact objective, a few steps' worth (formation's fit is a tube
#: after 900 steps, found at 1000 instead of 1500 with checks every 250)
DONE_EVERY = 100


@dataclass
class WarmStartReport:
    """What the fit achieved: the path's own peak speed and the fit's residuals."""

    epochs: int
    seconds: float
    path_peak_speed: float
    max_centre_error: float
    max_radius_error: float
    peak_speed: float
    waypoints: list[tuple[float, list[float]]] = field(default_factory=list)
    margin: float | None = None   # a plan's robustness: how far the centre may stray from it

    @property
    def follows_plan(self) -> bool:
        """Whether the fitted centre stays within the plan's robustness margin of it (True for
        a waypoint path, which states no margin)."""
        return self.margin is None or self.max_centre_error <= self.margin

    @property
    def lost_plan(self) -> bool:
        """Whether the fit strays from the plan by more than LOST_PLAN margins: training that
        starts there must find the task again on its own (a quick fit usually strays a few
        margins, which training corrects)."""
        return self.margin is not None and self.max_centre_error > LOST_PLAN * self.margin


def hermite_path(waypoints: list[Waypoint], t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and velocity ``(N, dim)`` of the C1 cubic Hermite path at times ``t: (N,)``.

    Knots are every waypoint's arrival and (if held) departure; the path is constant before the
    first knot, after the last, and over each hold. Tangents: zero at the ends, at held and
    ``stop`` waypoints; elsewhere Catmull-Rom ``(p_{k+1} - p_{k-1}) / (t_{k+1} - t_{k-1})``.
    """
    times, points, still = [], [], []
    for w in waypoints:
        times.append(w.t)
        points.append(w.point)
        still.append(w.stop)
        if w.hold > 0:
            times.append(w.t + w.hold)
            points.append(w.point)
            still.append(True)
    times_a, pts = np.asarray(times), np.stack(points)
    m = len(times_a)
    tang = np.zeros_like(pts)
    for k in range(1, m - 1):
        if not still[k]:
            tang[k] = (pts[k + 1] - pts[k - 1]) / (times_a[k + 1] - times_a[k - 1])
    pos = np.repeat(pts[:1], len(t), axis=0)
    vel = np.zeros_like(pos)
    pos[t >= times_a[-1]] = pts[-1]
    for k in range(m - 1):
        t0, t1 = times_a[k], times_a[k + 1]
        sel = (t >= t0) & (t < t1) if k < m - 2 else (t >= t0) & (t <= t1)
        if t1 <= t0 or not np.any(sel):
            continue
        h = t1 - t0
        s = ((t[sel] - t0) / h)[:, None]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        pos[sel] = h00 * pts[k] + h10 * h * tang[k] + h01 * pts[k + 1] + h11 * h * tang[k + 1]
        d00, d10 = (6 * s**2 - 6 * s) / h, 3 * s**2 - 4 * s + 1
        d01, d11 = (-6 * s**2 + 6 * s) / h, 3 * s**2 - 2 * s
        vel[sel] = d00 * pts[k] + d10 * tang[k] + d01 * pts[k + 1] + d11 * tang[k + 1]
    return pos, vel


#: samples of the fit per second and per move between two waypoints (the finer of the two)
FIT_PER_SECOND, FIT_PER_MOVE = 4, 8


def waypoint_grid(waypoints: list[Waypoint], horizon: float, most: int) -> np.ndarray:
    """Times at which the fit compares the network with a waypoint path: FIT_PER_SECOND a
    second, and at least FIT_PER_MOVE samples on the shortest move between two waypoints. The
    Hermite path is smooth between waypoints, so this resolves it; the collocation grid (the
    verifier's, often far finer) costs far more for a tube no better (docs/benchmarks.md). At
    most ``most`` samples (the collocation grid's size: a move of a millisecond must not make
    every step cost a million points)."""
    moves = [b.t - (a.t + a.hold) for a, b in zip(waypoints, waypoints[1:])]
    shortest = min((m for m in moves if m > 0), default=horizon)
    n = min(max(FIT_PER_SECOND * horizon, FIT_PER_MOVE * horizon / shortest), most - 1)
    return np.linspace(0.0, horizon, int(math.ceil(n)) + 1)


def spread_first_layer(net: TubeNet, timescale: float, seed: int) -> None:
    """Re-initialise the first hidden layer as smooth steps ``act(w (s - s_j))`` at centres s_j
    evenly over the horizon, with transition times log-uniform in [timescale, 10 timescale]
    seconds. A default-initialised layer varies on the scale of the whole horizon, and an MLP
    fits a path with features a few seconds long only very slowly from there."""
    layer = net.hidden[0]
    width = layer.weight.shape[0]
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        centres = torch.linspace(-1.0, 1.0, width)[torch.randperm(width, generator=gen)]
        seconds = timescale * 10.0 ** torch.rand(width, generator=gen)
        sign = torch.where(torch.rand(width, generator=gen) < 0.5, -1.0, 1.0)
        # tanh(w (s - s_j)) rises over ds ~ 2 / w, i.e. dt = t_f / w, with s = 2 t / t_f - 1
        w = sign * net.t_final / seconds
        layer.weight.copy_(w[:, None].to(layer.weight.dtype))
        layer.bias.copy_((-w * centres).to(layer.bias.dtype))


def plan_path(plan_file: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre, velocity ``(N, dim)`` at times ``t`` of the plan in ``plan.npz`` (linear
    interpolation of its samples), and the plan's robustness margin."""
    from pinstt.plan.store import read_plan

    stored, _ = read_plan(plan_file)
    pos = np.stack([np.interp(t, stored.t, stored.x[:, d]) for d in range(stored.x.shape[1])], 1)
    vel = np.stack([np.interp(t, stored.t, stored.v[:, d]) for d in range(stored.v.shape[1])], 1)
    return pos, vel, stored.robustness


#: acceleration changes smaller than this share of the plan's peak are not corners
CORNER_SHARE = 0.05
#: the widest network a plan asks for (a wider one trains slowly and bends sharply)
MOST_WIDTH = 128


def plan_corners(plan_file: Any) -> int:
    """How many times the plan's acceleration changes (a rest-to-rest move has four: start
    and end of its speed-up and of its slow-down; a smooth plan one per new piece): each
    is a bend the tube's centre must resolve with a feature of its own."""
    from pinstt.plan.store import read_plan

    stored, _ = read_plan(plan_file)
    if stored is None or len(stored.t) < 3:
        return 0
    acc = np.diff(stored.v, axis=0) / np.diff(stored.t)[:, None]
    peak = float(np.max(np.abs(acc)))
    if peak <= 0:
        return 0
    jump = np.any(np.abs(np.diff(acc, axis=0)) > CORNER_SHARE * peak, axis=1)
    # a change resolved over a few samples is one corner
    return int(np.sum(jump[1:] & ~jump[:-1]) + int(jump[0]))


def plan_width(plan_file: Any, default: int) -> int:
    """Hidden width for a tube fitted to a plan: UNITS_PER_CORNER units per corner of the plan
    (rounded up to a multiple of 16), at least ``default`` (the width derived from the
    horizon), at most MOST_WIDTH."""
    corners = plan_corners(plan_file)
    return int(min(MOST_WIDTH, max(default, 16 * math.ceil(UNITS_PER_CORNER * corners / 16))))


def plan_radius(margin: float, tube: dict[str, Any]) -> float:
    """Radius of a warm start from a plan of robustness ``margin``: half the margin (the tube
    then keeps the other half), at least 1.2 r_min, at most r_max."""
    radius = max(0.5 * margin, 1.2 * float(tube["r_min"]))
    if tube.get("r_max") is not None:
        radius = min(radius, 0.9 * float(tube["r_max"]))
    return radius


def corner_time(t: np.ndarray, vel: np.ndarray) -> float:
    """Seconds the path takes to change its velocity: peak speed over peak acceleration (the
    time scale of a plan's corners, which the quick fit's features must resolve)."""
    acc = np.gradient(vel, t, axis=0)
    peak_a = float(np.max(np.linalg.norm(acc, axis=-1)))
    peak_v = float(np.max(np.linalg.norm(vel, axis=-1)))
    return peak_v / peak_a if peak_a > 0 else float(t[-1])


def fit_head(net: TubeNet, t: torch.Tensor, goal: torch.Tensor, goal_v: torch.Tensor,
             x0: torch.Tensor, radius: float, v_weight: float, ridge: float = QUICK_RIDGE) -> None:
    """Set the output layer (in place) by ridge least squares so that c fits ``goal`` and dc/dt
    fits ``goal_v`` on ``t`` (the warm-start loss's weights, c(0) pinned to x0) and r is the
    constant ``radius``: the fit is linear in the head once the hidden layers are fixed."""
    with torch.no_grad():
        h, dh = net.features(t)
        n, width = h.shape
        one, zero = torch.ones(n, 1, dtype=h.dtype), torch.zeros(n, 1, dtype=h.dtype)
        pin = 10.0 ** 0.5
        rows = torch.cat([torch.cat([h, one], 1) / n ** 0.5,
                          torch.cat([dh, zero], 1) * (v_weight / n) ** 0.5,
                          torch.cat([h[:1], one[:1]], 1) * pin])
        scaled = (goal - net.c_offset) / net.c_scale
        target = torch.cat([scaled / n ** 0.5, goal_v / net.c_scale * (v_weight / n) ** 0.5,
                            (x0 - net.c_offset)[None] / net.c_scale * pin])
        gram = rows.T @ rows
        gram = gram + ridge * float(gram.diagonal().mean()) * torch.eye(width + 1, dtype=h.dtype)
        sol = torch.linalg.solve(gram, rows.T @ target)             # (width + 1, dim)
        d = net.dim
        net.head.weight[:d] = sol[:width].T.to(net.head.weight.dtype)
        net.head.bias[:d] = sol[width].to(net.head.bias.dtype)
        net.head.weight[d] = 0.0
        level = max((radius - net.r_floor) / net.r_scale, 1e-6)
        net.head.bias[d] = math.log(math.expm1(level))             # softplus^-1


def warm_start(net: TubeNet, spec: ir.Spec, case: CaseConfig, coll: Collocation, *,
               stream: Any = None, plan: Any = None, setting: Any = None,
               quick: bool = False, done: Callable[[TubeNet], bool] | None = None
               ) -> WarmStartReport:
    """Fit ``net`` (in place) to the case's ``training.warm_start`` path (its waypoints, or the
    planner's plan.npz ``plan`` when the setting is ``plan``); ``setting`` overrides the case's
    (train passes 'plan' for a plan given to a case that states no warm start). ``quick``:
    smooth-step features on the path's corner time scale (or the stated timescale), the head by
    least squares (:func:`fit_head`), then at most QUICK_EPOCHS Adam steps. ``done``: asked
    every DONE_EVERY steps whether the fit already is a tube training would accept (every loss
    term zero); the fit stops there, since more of it would only be undone by training."""
    from pinstt.certify.task import initial_state

    start = time.perf_counter()
    settings = setting if setting is not None else case.training["warm_start"]
    settings_kind = "plan" if settings == "plan" else "waypoints"
    x0 = initial_state(spec, case)
    # the collocation grid, or 4 a second if that is finer: a plan's rest-to-rest moves can be
    # short; a waypoint path is fitted on its own grid, never a finer one than this
    finest = max(len(coll.t), 4 * int(spec.horizon) + 1)
    if settings == "plan":
        if plan is None:
            raise ConfigError(f"{case.path}: key 'training.warm_start' is 'plan' but no plan was "
                              "given: run 'pinstt plan' and pass its plan.npz (pinstt train --plan)")
        t_np = np.linspace(0.0, spec.horizon, finest)
        target, vel, margin = plan_path(plan, t_np)
        waypoints: list[Waypoint] = []
        settings = {"radius": plan_radius(margin, case.tube), "epochs": PLAN_EPOCHS}
        # a plan with more corners than the network the horizon gives resolves: features
        # spread at half its corner time, the head by least squares (then Adam, as ever)
        intricate = plan_width(plan, 0) > int(case.tube["width"])
        if intricate:
            settings["timescale"] = min(corner_time(t_np, vel) / 2, spec.horizon / 10)
            settings["solve_head"] = True
    elif isinstance(settings, dict):
        waypoints = parse_waypoints(spec, case, x0)
        t_np = waypoint_grid(waypoints, spec.horizon, finest)
        target, vel = hermite_path(waypoints, t_np)
    else:
        raise ConfigError(f"{case.path}: key 'training.warm_start' needs waypoints or 'plan' (see "
                          "pinstt/tube/warm_start.py)")
    if quick:
        # features from the path's corner time (or the stated timescale) up to ten times it, at
        # least one per width-th of the horizon (so they tile it), at most a tenth of it
        corner = float(settings.get("timescale") or corner_time(t_np, vel))
        settings = {**settings, "epochs": min(int(settings.get("epochs", DEFAULT_EPOCHS)),
                                              QUICK_EPOCHS),
                    "learning_rate": QUICK_LEARNING_RATE,
                    "timescale": min(max(corner, spec.horizon / net.width), spec.horizon / 10)}
    if settings.get("timescale"):
        spread_first_layer(net, float(settings["timescale"]), int(case.training["seed"]))
    epochs = int(settings.get("epochs", DEFAULT_EPOCHS))
    radius = float(settings.get("radius", 1.5 * float(case.tube["r_min"])))
    lr = float(settings.get("learning_rate", case.training.get("learning_rate")
                            or COLD_LEARNING_RATE))
    path_speed = float(np.max(np.linalg.norm(vel, axis=-1)))
    dtype = net.c_scale.dtype
    t = torch.as_tensor(t_np, dtype=dtype)
    goal = torch.as_tensor(target, dtype=dtype)
    goal_v = torch.as_tensor(vel, dtype=dtype)
    x0_t = torch.as_tensor(x0, dtype=dtype)
    scale = net.c_scale
    l_c = float(case.tube["L_c"]) * (1.0 - float(case.tube["rate_margin"]))
    opt = Adam(net.parameters(), lr=lr)
    sched = CosineAnnealing(opt, max(epochs, 1), eta_min=lr * 0.02)
    # the velocity term compares velocities over a tenth of the horizon, so it weighs about as
    # much as the position term; the radius term is relative; c(0) = x0 (the start condition)
    # weighs ten times the whole path
    v_weight = 0.1 * (spec.horizon / 10) ** 2
    best: tuple[float, dict[str, torch.Tensor]] | None = None
    if quick or settings.get("solve_head"):  # the linear part of the fit at once
        fit_head(net, t, goal, goal_v, x0_t, radius, v_weight)
        with torch.no_grad():
            error = float((net(t)[0] - goal).norm(dim=-1).max())
        if settings.get("solve_head"):   # a plan with many corners: keep the solved fit
            best = (error, {k: v.clone() for k, v in net.state_dict().items()})
        if settings.get("solve_head") and quick and error <= margin:
            epochs = 0   # already within the plan's margin: Adam would only move it away
    with Progress(epochs, "warm start", unit="epoch", enabled=stream is not None,
                  stream=stream) as bar:
        for epoch in range(1, epochs + 1):
            opt.zero_grad(set_to_none=True)
            c, r, dc, _ = net(t)
            err = (c - goal) / scale
            blocks = dc.reshape(dc.shape[0], spec.layout.n_agents, -1)  # L_c bounds each agent
            speed = torch.sqrt((blocks * blocks).sum(-1) + 1e-12)
            loss = ((err * err).sum(-1).mean()
                    + v_weight * (((dc - goal_v) / scale) ** 2).sum(-1).mean()
                    + 1e-2 * ((r - radius) ** 2).mean() / max(radius, 1e-3) ** 2
                    + torch.relu(speed - l_c).mean()
                    + 10.0 * (((c[0] - x0_t) / scale) ** 2).sum())
            loss.backward()
            opt.step()
            sched.step()
            if epoch % 25 == 0 or epoch == epochs:
                bar.set(epoch, f"fit loss {float(loss.detach()):.3e}")
            if done is not None and epoch % DONE_EVERY == 0 and epoch < epochs and done(net):
                bar.set(epoch, f"fit loss {float(loss.detach()):.3e}; already a tube, fit stops")
                epochs = epoch
                break
    with torch.no_grad():
        if best is not None and float((net(t)[0] - goal).norm(dim=-1).max()) > best[0]:
            net.load_state_dict(best[1])   # Adam moved the solved fit away: keep the solved one
        c, r, dc, _ = net(t)
        report = WarmStartReport(
            epochs, time.perf_counter() - start, path_speed,
            float((c - goal).norm(dim=-1).max()), float((r - radius).abs().max()),
            float(dc.norm(dim=-1).max()), [(w.t, w.point.tolist()) for w in waypoints],
            margin if settings_kind == "plan" else None)
    return report
