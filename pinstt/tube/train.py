"""Physics-informed training of the tube (paper Sec. 3.1, Algorithm 1).

Loss ``sum w_i L_i``: L1 radius >= r_d, L2 robustness >= delta (the sound interval robustness
of the tube inflated exactly as the verifier inflates it, or the paper's sampled signals with
the margin eta_hat = -L eps), L3 ``||dc/dt|| <= L_c``, L4 ``|dr/dt| <= L_r`` (analytic
derivatives), and the start condition ``||x0 - c(0)|| <= r(0) - margin``. Early epochs use a
smooth (log-sum-exp) robustness whose temperature decays to zero, so every part of the task
pulls on the tube; training stops as soon as every hinge of the exact loss is zero. Then the
verifier's own checks run on the tube (:mod:`pinstt.tube.trainer_checks`); while one falls
short, its target is raised by the shortfall and training goes on (:func:`_certify`). A task is
declared infeasible (InfeasibleError, exit 3) only with a proof, the reachability bound checked
before training; a loss that stalls above zero is "no tube found" (NoTubeFoundError, exit 7),
with each remaining term, the target it was held to and the settings to change.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import torch

from pinstt.case.config import CaseConfig
from pinstt.case.defaults import schedule
from pinstt.certify.checks import _finite
from pinstt.certify.collocation import Collocation, unit_sphere
from pinstt.certify.reach import reach_upper_bound
from pinstt.certify.task import initial_state, theorem_lipschitz  # noqa: F401 - re-exported
from pinstt.errors import ConfigError, InfeasibleError, NoTubeFoundError
from pinstt.stl import ir
from pinstt.stl.backend import TorchOps
from pinstt.stl.goals import training_goals
from pinstt.stl.semantics import robustness
from pinstt.stl.tube_bounds import tube_robustness
from pinstt.tube.network import TubeNet
from pinstt.tube.optim import Adam, ReduceOnPlateau
from pinstt.tube.soft import SoftTorchOps
from pinstt.util.progress import Progress



@dataclass
class TrainReport:
    """What training achieved: epochs, time, the final hinge terms and worst robustness."""

    epochs: int
    seconds: float
    terms: dict[str, float]
    robustness: float
    eta_hat: float
    lipschitz: float
    history: list[dict[str, float]] = field(default_factory=list)
    snapshots: list[dict[str, Any]] = field(default_factory=list)
    #: the verifier's checks run by training (pinstt.tube.trainer_checks): each round, what was
    #: short and which target moved; whether the tube part ("passed") and tracking part hold
    certification: dict[str, Any] = field(default_factory=dict)



def workspace_scale(spec: ir.Spec, x0: np.ndarray) -> np.ndarray:
    """Half-extent per component of the box holding x0 and every bounded region's centre."""
    points = [x0]
    for _, shape in spec.regions:
        for s in ir.shapes_of(shape):
            if isinstance(s, (ir.Ball, ir.Box)) and len(s.center) == spec.layout.agent_dim:
                points.append(np.tile(s.center, spec.layout.n_agents))
    pts = np.stack(points)
    half = (pts.max(0) - pts.min(0)) / 2
    return np.maximum(half, 0.5)


def build_network(spec: ir.Spec, case: CaseConfig, width: int | None = None,
                  depth: int | None = None) -> TubeNet:
    """A fresh tube network for ``spec`` whose centre starts at x0 with a radius containing it
    (``width``, ``depth``: instead of tube.width, tube.depth)."""
    tube = case.tube
    x0 = initial_state(spec, case)
    net = TubeNet(spec.layout.dim, spec.horizon, width=width or tube["width"],
                  depth=depth or tube["depth"],
                  activation=tube["activation"],
                  r_floor=tube["r_min"] + 2 * tube["float_tolerance"], c_offset=x0.tolist(),
                  c_scale=workspace_scale(spec, x0).tolist(), r_scale=1.0)
    with torch.no_grad():
        net.head.weight.mul_(0.01)
        net.head.bias.zero_()
        r0 = max(2.0 * tube["r_min"], 4.0 * tube["start_margin"], 0.1)
        net.head.bias[-1] = math.log(math.expm1(r0))  # softplus^-1: r(t) ~ r_min + r0
    return net


def start_fraction(case: CaseConfig, dim: int) -> float:
    """Largest e_x(0) = ||x0 - c(0)|| / r(0) (with 20 % slack) for which the Stage I reference
    velocity keeps the initial velocity error inside the funnel: |v0_i| + Psi(e) vbar_i < p_v,i
    (Theorem 4.1's ``|e_v(0)| < p_v``). 1.0 for models without a velocity-level funnel."""
    from pinstt.case.config import per_axis
    from pinstt.case.robots import load, robot
    from pinstt.certify.psi import make_psi

    system, ctrl = case.system, case.controller
    declared = robot(system["model"])
    if isinstance(declared.start_fraction, str):   # the robot's own constraint
        return float(load(declared.start_fraction)(case))
    if declared.start_fraction is not None or "velocity_limit" not in system:
        return declared.start_fraction or 0.9
    if ctrl.get("law", "feedforward") == "feedforward":  # zeta = max(e_x(0), 1/kappa)
        return min(0.9, 1.0 / float(ctrl.get("kappa", 1.5)))
    vbar = np.asarray(per_axis(system["velocity_limit"], dim, "system.velocity_limit", case.path))
    p_v = np.asarray(per_axis(ctrl["p_v"], dim, "controller.p_v", case.path))
    v0 = np.abs(np.asarray(system.get("initial_velocity", [0.0] * dim), dtype=float))
    psi = make_psi(ctrl.get("psi"))
    allowed = float(np.min((p_v - v0) / vbar))
    if allowed <= 0:
        raise ConfigError(f"{case.path}: key 'system.initial_velocity' {v0.tolist()} already "
                          f"exceeds the funnel width controller.p_v = {p_v.tolist()}")
    lo, hi = 0.0, 1.0
    for _ in range(60):  # Psi is increasing on [0, 1]
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if float(psi(np.array(mid))) < 0.8 * allowed else (lo, mid)
    return lo



def rate_hinge(excess: torch.Tensor) -> torch.Tensor:
    """Hinge of a rate bound: the mean excess plus the largest one. The verifier bounds the
    supremum, and the mean alone barely pulls on the few points left above the target, so a
    small tail takes many epochs (docs/benchmarks.md)."""
    return torch.relu(excess).mean() + torch.relu(excess.max())


class TubeObjective:
    """The training loss on a collocation set; ``terms`` returns each hinge term."""

    def __init__(self, spec: ir.Spec, case: CaseConfig, coll: Collocation, dtype: torch.dtype) -> None:
        self.spec, self.case, self.coll = spec, case, coll
        tube = case.tube
        self.t = torch.as_tensor(coll.t, dtype=dtype)
        self.x0 = torch.as_tensor(initial_state(spec, case), dtype=dtype)
        self.agents, self.agent_dim = spec.layout.n_agents, spec.layout.agent_dim
        self.l_c, self.l_r = float(tube["L_c"]), float(tube["L_r"])
        keep = 1.0 - float(tube["rate_margin"])
        self.speed_limit, self.rate_limit = keep * self.l_c, keep * self.l_r
        self.inflate = (self.l_c + self.l_r) * coll.spacing / 2  # the verifier's inflation
        self.delta = float(tube["delta"])
        self.start_margin = float(tube["start_margin"])
        self.start_fraction = start_fraction(case, spec.layout.dim)
        self.r_min = float(tube["r_min"])
        self.r_max = tube.get("r_max")
        self.mode = tube["robustness"]
        self.ops = TorchOps()
        if self.mode == "sampled":
            dirs = unit_sphere(coll.theta) * coll.lam[:, None]
            self.offsets = torch.as_tensor(dirs, dtype=dtype)  # (M, n)
        # the paper's margin eta_hat = -L eps for the sampled mode (Theorem 3.3); the interval
        # mode needs none, its bound holds for every signal in the tube
        self.eta_hat, self.lipschitz = 0.0, 0.0
        if self.mode == "sampled":
            self.lipschitz = theorem_lipschitz(spec, case, coll.eps, float(tube.get("r_max") or 1.0))
            eta = tube.get("eta_hat", "paper")
            self.eta_hat = -self.lipschitz * coll.eps if eta == "paper" else -float(eta)
        self.goals = training_goals(spec.formula, spec.layout, initial_state(spec, case))
        # the rate and radius hinges also act at fresh random times each epoch, so the tube
        # cannot meet them on the grid and break them in between (the verifier would refuse)
        self.random_times = torch.Generator().manual_seed(int(case.training["seed"]))
        self.start_velocity = _start_velocity_target(case, spec, dtype)
        self.tracking = _tracking_target(case, spec, coll.t, keep, dtype)

    def robustness(self, c: torch.Tensor, r: torch.Tensor, temperature: float) -> torch.Tensor:
        """Robustness of each training goal, (G,): the lower bound over the inflated tube, or
        the worst sampled signal."""
        ops = SoftTorchOps(temperature) if temperature > 0 else self.ops
        values = []
        for goal in self.goals:
            spec = replace(self.spec, formula=goal)
            if self.mode == "interval":
                rad = (r + self.inflate)[:, None].expand(-1, self.agents)
                values.append(tube_robustness(spec, c, rad, self.coll.spacing, ops=ops).lo)
                continue
            offsets = self.offsets.repeat(1, self.agents)  # every agent on the same sample
            signals = c[None] + r[None, :, None] * offsets[:, None, :]  # (M, N, K n)
            rho = robustness(spec, signals, self.coll.spacing, ops=ops)
            values.append(rho.min() if temperature == 0
                          else -temperature * torch.logsumexp(-rho / temperature, 0))
        return torch.stack(values)

    def start_distance(self, c0: torch.Tensor) -> torch.Tensor:
        """Largest distance of an agent's initial position from its ball's centre at t = 0."""
        gap = (self.x0 - c0).reshape(self.agents, self.agent_dim)
        return torch.linalg.norm(gap, dim=-1).max()

    def terms(self, net: TubeNet, temperature: float) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """Hinge terms (each zero when satisfied) and the exact-or-soft robustness value."""
        n = self.t.shape[0]
        between = torch.rand(n, generator=self.random_times, dtype=self.t.dtype)
        times = torch.cat([self.t, between * self.spec.horizon])
        # one pass over the grid and the random times (with second rates when tracking needs them)
        tube = net.second(times) if self.tracking is not None else net(times)
        c, r, dc, dr = tube[:4]
        rho = self.robustness(c[:n], r[:n], temperature)
        # L_c bounds each agent's own centre speed (one agent: the whole centre)
        blocks = dc.reshape(dc.shape[0], self.agents, self.agent_dim)
        speed = torch.sqrt((blocks * blocks).sum(-1) + 1e-12)
        terms = {
            "radius": torch.relu(self.r_min - r).mean(),
            "robustness": torch.relu(self.delta - self.eta_hat - rho).sum(),
            "speed": rate_hinge(speed - self.speed_limit),
            "radius_rate": rate_hinge(dr.abs() - self.rate_limit),
            "start": torch.relu(self.start_distance(c[0]) - self.start_fraction * r[0]
                                + self.start_margin),
        }
        if self.start_velocity is not None:
            terms["start_velocity"] = self.start_velocity_error(c[0], r[0], dc[0], dr[0])
        if self.tracking is not None:
            terms["tracking"] = self.tracking_error(times, *tube[1:])
        if self.r_max is not None:
            terms["radius"] = terms["radius"] + torch.relu(r - float(self.r_max)).mean()
        return terms, rho.min()

    def rates_within_half_margin(self, net: TubeNet, terms: dict[str, float]) -> bool:
        """Whether a run whose only positive terms are the rate hinges (speed, radius_rate) may
        stop there: their targets keep rate_margin below L_c and L_r so that what happens
        between samples stays within the limits; a tube whose speeds and radius rate, on a grid
        ten times finer than the collocation one, keep half of that margin is handed to the
        verifier, which proves the limits over continuous time (a stalled hinge of ~1e-5 costs
        an attempt otherwise)."""
        if any(v > 0 for k, v in terms.items() if k not in ("speed", "radius_rate")):
            return False
        keep = 1.0 - 0.5 * float(self.case.tube["rate_margin"])
        t = torch.linspace(0.0, self.spec.horizon, 10 * (self.t.shape[0] - 1) + 1,
                           dtype=self.t.dtype)
        with torch.no_grad():  # the terms of the network as it is now, not before its last step
            now, _ = self.terms(net, 0.0)
            if any(float(v) > 0 for k, v in now.items() if k not in ("speed", "radius_rate")):
                return False
            _, _, dc, dr = net(t)
            blocks = dc.reshape(dc.shape[0], self.agents, self.agent_dim)
            speed = float(torch.linalg.norm(blocks, dim=-1).max())
            rate = float(dr.abs().max())
        return speed <= keep * self.l_c and rate <= keep * self.l_r

    def worst_values(self, net: TubeNet) -> dict[str, Any]:
        """What each training target measures, at its worst, for the tube as it is: on the grid
        and on a grid ten times finer (the rate, radius and tracking terms)."""
        n = self.t.shape[0]
        fine = torch.linspace(0.0, self.spec.horizon, 10 * (n - 1) + 1, dtype=self.t.dtype)
        times = torch.cat([self.t, fine])
        with torch.no_grad():
            tube = net.second(times) if self.tracking is not None else net(times)
            c, r, dc, dr = tube[:4]
            rho = self.robustness(c[:n], r[:n], 0.0)
            blocks = dc.reshape(dc.shape[0], self.agents, self.agent_dim)
            out: dict[str, Any] = {
                "robustness": float(rho.min()) + self.eta_hat,
                "speed": float(torch.linalg.norm(blocks, dim=-1).max()),
                "radius_rate": float(dr.abs().max()),
                "radius": float(r.min()),
                "start": float(self.start_fraction * r[0] - self.start_distance(c[0])),
            }
            if self.start_velocity is not None:
                v0, beta0, _ = self.start_velocity
                gap = (self.x0 - c[0]).reshape(self.agents, self.agent_dim)
                v_r0 = dc[0] + ((dr[0] - beta0)[:, None] * gap / r[0]).reshape(-1)
                out["start_velocity"] = (v0 - v_r0).abs()
            if self.tracking is not None:
                rate, speed, rate_cap, speed_cap = self.tracking_quantities(times, *tube[1:])
                out["tracking_rate"] = float((rate - rate_cap).max())
                out["tracking_speed"] = float((speed - speed_cap).max())
        return out

    def move_target(self, net: TubeNet, target: str, amount: float) -> tuple[float, float]:
        """Tighten one training target by ``amount`` beyond the stricter of the target and the
        tube's own worst value now (a bound the tube already keeps with room to spare would
        not pull otherwise); (before, after), for the log. Lower bounds (robustness, radius,
        start) move up, upper bounds (speed, radius_rate, start_velocity and the tracking caps,
        as one shift of every cap) move down."""
        worst = self.worst_values(net)
        if target == "robustness":
            before = self.delta
            self.delta = max(self.delta, worst["robustness"]) + amount
            return before, self.delta
        if target == "radius":
            before = self.r_min
            self.r_min = max(self.r_min, worst["radius"]) + amount
            return before, self.r_min
        if target == "start":
            before = self.start_margin
            self.start_margin = max(self.start_margin, worst["start"]) + amount
            return before, self.start_margin
        if target == "speed":
            before = self.speed_limit
            self.speed_limit = max(min(self.speed_limit, worst["speed"]) - amount, 0.0)
            return before, self.speed_limit
        if target == "radius_rate":
            before = self.rate_limit
            self.rate_limit = max(min(self.rate_limit, worst["radius_rate"]) - amount, 0.0)
            return before, self.rate_limit
        if target == "start_velocity" and self.start_velocity is not None:
            v0, beta0, half = self.start_velocity
            moved = torch.clamp(torch.minimum(half, worst["start_velocity"]) - amount, min=0.0)
            self.start_velocity = (v0, beta0, moved)
            return float(half.min()), float(moved.min())
        if target in ("tracking_rate", "tracking_speed") and self.tracking is not None:
            key = "rate_cap" if target == "tracking_rate" else "speed_cap"
            cap = self.tracking[key]
            shift = amount + max(0.0, -worst[target])
            self.tracking = {**self.tracking, key: torch.clamp(cap - shift, min=0.0)}
            return float(cap.min()), float(self.tracking[key].min())
        raise ValueError(f"no training target {target!r} in this objective")

    def tracking_quantities(self, times: torch.Tensor, r: torch.Tensor, dc: torch.Tensor,
                            dr: torch.Tensor, d2c: torch.Tensor, d2r: torch.Tensor
                            ) -> tuple[torch.Tensor, ...]:
        """(reference rate, velocity, rate cap, speed cap) of the tracking term at ``times``
        (the grid first): the quantities :meth:`tracking_error` holds within their caps."""
        tr = self.tracking_at(times)
        r, dr, d2r = r[:, None], dr.abs()[:, None], d2r.abs()[:, None]
        rate = (d2c.abs() + (d2r + tr["beta_rate"]) * tr["zeta"]
                + (dr + tr["beta"]) * (tr["beta"] * tr["zeta"] + tr["gamma"]) / r
                + tr["gamma_rate"])
        speed = dc.abs() + (dr + tr["beta"]) * tr["zeta"] + tr["gamma"]
        return rate, speed, tr["rate_cap"], tr["speed_cap"]

    def tracking_error(self, times: torch.Tensor, r: torch.Tensor, dc: torch.Tensor,
                       dr: torch.Tensor, d2c: torch.Tensor, d2r: torch.Tensor) -> torch.Tensor:
        """Hinge on the tracking proof's pointwise quantities on the grid (feedforward law):
        the reference rate |c_i''| + (|r''| + |beta'|) zeta + (|r'| + beta)(beta zeta + gamma_i)/r
        + |gamma_i'| within (1 - rate_margin) of the drift budget the input limit leaves
        (pinstt.certify.design), and the velocity |c_i'| + (|r'| + beta) zeta + gamma_i within
        (1 - rate_margin) of the velocity limit. The verifier proves the same quantities, over
        every time cell: so the term acts on the grid and at the random times too, where it
        takes the worse of the two neighbouring grid points' funnel and caps."""
        rate, speed, rate_cap, speed_cap = self.tracking_quantities(times, r, dc, dr, d2c, d2r)
        return torch.relu(rate - rate_cap).mean() + torch.relu(speed - speed_cap).mean()

    def tracking_at(self, times: torch.Tensor) -> dict[str, Any]:
        """The tracking term's funnel and caps at ``times`` (the grid, then random times): the
        grid's own values, and at a random time the larger funnel quantities and smaller caps of
        the grid points either side of it."""
        tr, n = self.tracking, self.t.shape[0]
        spacing = float(self.coll.spacing)
        lo = torch.clamp((times[n:] / spacing).floor().long(), 0, n - 1)
        hi = torch.clamp(lo + 1, max=n - 1)
        out: dict[str, Any] = {"zeta": tr["zeta"]}
        for key in ("gamma", "gamma_rate", "beta", "beta_rate"):
            out[key] = torch.cat([tr[key], torch.maximum(tr[key][lo], tr[key][hi])])
        for key in ("rate_cap", "speed_cap"):
            out[key] = torch.cat([tr[key], torch.minimum(tr[key][lo], tr[key][hi])])
        return out

    def start_velocity_error(self, c0: torch.Tensor, r0: torch.Tensor, dc0: torch.Tensor,
                             dr0: torch.Tensor) -> torch.Tensor:
        """Hinge on |v0 - v_r(0)| above half the funnel width p_v (feedforward law): a tube that
        starts at the robot's own velocity lets a narrow funnel, and so a small proven
        |dv_r/dt|, hold from t = 0 (docs/tracking-proof.md)."""
        v0, beta0, half_p = self.start_velocity
        gap = (self.x0 - c0).reshape(self.agents, self.agent_dim)
        v_r0 = dc0 + ((dr0 - beta0)[:, None] * gap / r0).reshape(-1)
        return torch.relu((v0 - v_r0).abs() - half_p).sum()


def _tracking_target(case: CaseConfig, spec: ir.Spec, t: np.ndarray, keep: float,
                     dtype: torch.dtype) -> dict[str, Any] | None:
    """The funnel, beta and the caps of the ``tracking`` term on the grid t (N,); None unless
    the case runs the feedforward law on a point-mass model."""
    from pinstt.certify.design import drift_budget
    from pinstt.certify.tracking import tracking_setup
    from pinstt.tube.trainer_checks import proof_applies

    if not proof_applies(case):
        return None
    setup = tracking_setup(case, spec)
    spread = setup.p_v - setup.q_v
    gamma = spread * np.exp(-setup.mu_v * t[:, None]) + setup.q_v  # (N, m)
    gamma_rate = setup.mu_v * spread * np.exp(-setup.mu_v * t[:, None])
    blocks = (setup.agents, setup.block)
    beta = np.repeat(setup.kappa * np.linalg.norm(gamma.reshape(-1, *blocks), axis=2),
                     setup.block, axis=1)
    beta_rate = np.repeat(setup.kappa * np.linalg.norm(gamma_rate.reshape(-1, *blocks), axis=2),
                          setup.block, axis=1)
    budget = drift_budget(gamma, setup, setup.tolerance) - setup.w_bar
    as_t = lambda a: torch.as_tensor(a, dtype=dtype)  # noqa: E731
    return {"gamma": as_t(gamma), "gamma_rate": as_t(gamma_rate), "beta": as_t(beta),
            "beta_rate": as_t(beta_rate), "zeta": 1.0 / setup.kappa,
            "rate_cap": as_t(keep * np.maximum(budget, 0.0)),
            "speed_cap": as_t(keep * np.broadcast_to(setup.velocity_limit, gamma.shape))}


def _start_velocity_target(case: CaseConfig, spec: ir.Spec, dtype: torch.dtype
                           ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
    """(v0, beta0 per agent, p_v / 2) for the start-velocity hinge; None unless the case runs
    the feedforward law on a point-mass model."""
    from pinstt.certify.tracking import _axes
    from pinstt.tube.trainer_checks import proof_applies

    if not proof_applies(case):
        return None
    system, ctrl = case.system, case.controller
    m, block = spec.layout.dim, spec.layout.agent_dim
    p_v = _axes(ctrl["p_v"], m, block, "controller.p_v", case.path)
    v0 = _axes(system.get("initial_velocity", 0.0), m, block, "system.initial_velocity",
               case.path)
    beta0 = float(ctrl.get("kappa", 1.5)) * np.linalg.norm(p_v.reshape(-1, block), axis=1)
    return (torch.as_tensor(v0, dtype=dtype), torch.as_tensor(beta0, dtype=dtype),
            torch.as_tensor(p_v / 2, dtype=dtype))


def reachability_bound(spec: ir.Spec, case: CaseConfig, coll: Collocation) -> float:
    """An upper bound of the robustness of every signal within (L_c + L_r) t of x0.

    Any tube that contains x0 at t = 0 and moves within the rate limits contains a signal
    staying in ``B(x0, (L_c + L_r) t)`` (its point nearest x0), and that signal must satisfy
    the task. So if even the best signal of that reach set cannot (upper bound < 0), the task is
    infeasible at the declared limits, and training need not start (:mod:`pinstt.certify.reach`).
    """
    rate = float(case.tube["L_c"]) + float(case.tube["L_r"])
    return reach_upper_bound(spec, initial_state(spec, case), rate, coll.t, coll.spacing)


def refuse_if_unreachable(spec: ir.Spec, case: CaseConfig, coll: Collocation) -> None:
    """Raise InfeasibleError (a proof) at once when :func:`reachability_bound` is negative."""
    best_possible = reachability_bound(spec, case, coll)
    if best_possible >= 0:
        return
    rate = float(case.tube["L_c"]) + float(case.tube["L_r"])
    error = InfeasibleError(
        "infeasible: specification cannot be achieved within the declared limits (proof: the "
        "reachability bound): no signal that starts at the initial state and moves at most "
        f"L_c + L_r = {rate:g} m/s can satisfy it (its robustness is at most "
        f"{best_possible:+.4f}). Move the targets, widen the time windows, or raise tube.L_c / "
        "tube.L_r (and the robot limits they rest on).")
    error.report = TrainReport(0, 0.0, {}, best_possible, 0.0, 0.0,  # type: ignore[attr-defined]
                               [{"epoch": 0, "reachability_upper_bound": best_possible}])
    raise error


def train(spec: ir.Spec, case: CaseConfig, coll: Collocation, *, progress: bool = True,
          stream: Any = None, plan: Any = None, plan_failed: bool = False
          ) -> tuple[TubeNet, TrainReport]:
    """Train a tube for ``spec``. InfeasibleError only with a proof (the reachability bound,
    before training); NoTubeFoundError when training ends with a loss term still positive.

    A plan warm start is tried quick first (least-squares fit, at most QUICK_ATTEMPT_EPOCHS of
    training); when that finds no tube, training starts again from the
    full fit, with every setting as stated. The report counts both attempts' epochs and time."""
    settings = case.training
    stream = sys.stderr if stream is None else stream  # the stderr of now, not of the import
    refuse_if_unreachable(spec, case, coll)
    torch.set_num_threads(int(settings["threads"]))
    # fit the centre to the waypoint path or the plan first; a plan given without a stated
    # warm start is used (training.warm_start defaults to the plan when there is one)
    warm = settings.get("warm_start") or ("plan" if plan is not None else None)
    # (a waypoint path is the user's own, fitted with their settings: the quick fit saves no
    # time there, docs/benchmarks.md)
    quick_first = warm == "plan" and bool(settings["quick_attempt"])
    t0 = time.perf_counter()  # the warm start counts as training time
    if quick_first:
        try:
            return _attempt(spec, case, coll, warm, plan, progress, stream, t0, quick=True,
                            plan_failed=plan_failed)
        except NoTubeFoundError as exc:
            first = exc.report  # type: ignore[attr-defined]
            if progress:
                print(f"train: the quick fit to the path found no tube in {first.epochs} epochs "
                      f"({_positive(first.terms)} left); starting again from the full fit",
                      file=stream)
    return _attempt(spec, case, coll, warm, plan, progress, stream, t0, quick=False,
                    before=first if quick_first else None, plan_failed=plan_failed)


def network_shape(case: CaseConfig, warm: Any, plan: Any) -> tuple[int | None, int | None]:
    """(width, depth) a plan asks for when the case states neither (None: tube.width,
    tube.depth): :func:`pinstt.tube.warm_start.plan_width` units, and two layers when that is
    wider than the horizon's network (the least-squares fit to the plan resolves its corners
    best on one layer of features between two)."""
    if warm != "plan" or plan is None:
        return None, None
    from pinstt.files.settings import read_yaml
    from pinstt.tube.warm_start import plan_width

    stated = read_yaml(case.path).get("tube") or {}
    if "width" in stated or "depth" in stated:
        return None, None
    width = plan_width(plan, int(case.tube["width"]))
    if width <= int(case.tube["width"]):
        return None, None
    return width, 2


def _positive(terms: dict[str, float]) -> str:
    """The loss terms still above zero, as 'name value, ...' for a progress line."""
    return ", ".join(f"{k} {v:.3g}" for k, v in terms.items() if v > 0)


#: epochs of the quick first attempt (a few times what a successful one takes on the generated
#: tasks, docs/benchmarks.md): a task it does not solve goes on to the full fit soon
QUICK_ATTEMPT_EPOCHS = 400


def _attempt(spec: ir.Spec, case: CaseConfig, coll: Collocation, warm: Any, plan: Any,
             progress: bool, stream: Any, t0: float, *, quick: bool,
             before: TrainReport | None = None, plan_failed: bool = False
             ) -> tuple[TubeNet, TrainReport]:
    """One training run from a fresh network (seeded), after the warm start ``warm``, then the
    verifier's checks on it, training on with each short check's target raised until they pass
    (:func:`_certify`)."""
    settings = case.training
    torch.manual_seed(int(settings["seed"]))
    dtype = torch.float64 if settings["dtype"] == "float64" else torch.float32
    net = build_network(spec, case, *network_shape(case, warm, plan)).to(dtype)
    objective = TubeObjective(spec, case, coll, dtype)
    weights = {"start_velocity": 1.0, "tracking": 1.0, **settings["weights"]}
    if warm:
        from pinstt.tube.warm_start import warm_start

        def accepted(candidate: TubeNet) -> bool:
            """Whether every weighted loss term of the exact objective is zero already."""
            with torch.no_grad():
                terms, _ = objective.terms(candidate, 0.0)
            return all(float(weights[k]) * float(v) == 0.0 for k, v in terms.items())

        fit = warm_start(net, spec, case, coll, stream=stream if progress else None, plan=plan,
                         setting=warm, quick=quick, done=accepted)
        if quick and fit.lost_plan:
            # the quick fit lost the plan: training would start far outside the task, so the
            # full fit goes next at once
            error = NoTubeFoundError(f"the quick fit strays {fit.max_centre_error:.3g} from the "
                                     f"plan (its margin {fit.margin:.3g})")
            error.report = TrainReport(  # type: ignore[attr-defined]
                0, time.perf_counter() - t0, {"fit": fit.max_centre_error}, -math.inf,
                objective.eta_hat, objective.lipschitz)
            raise error
    learning_rate, soft_temperature = schedule(settings, warm=bool(warm))
    max_epochs, patience = int(settings["max_epochs"]), int(settings["patience"])
    if quick:
        max_epochs, patience = min(max_epochs, QUICK_ATTEMPT_EPOCHS), max(1, patience // 2)
    # soft_temperature is relative to the workspace size: gaps between sub-formulas are
    # metres apart, and log-sum-exp only mixes terms within a few temperatures of each other
    run = _Run(net, objective, weights, learning_rate, patience,
               soft_temperature * float(np.max(net.c_scale.numpy())), float(settings["soft_decay"]))
    with Progress(max_epochs, "train", unit="epoch", enabled=progress, stream=stream) as bar:
        stopped = run.epochs(max_epochs, bar)
    if not run.stalled() or objective.rates_within_half_margin(net, run.exact_terms):
        if run.stalled() and progress:
            print(f"train: stopped with {_positive(run.exact_terms)} above the (1 - rate_margin) "
                  "targets, within half the rate margin on a 10x finer grid: the verifier's "
                  "checks decide", file=stream)
        net, stopped = _certify(run, spec, case, max_epochs, progress, stream)
    report = run.report(t0, before)
    if not report.certification.get("passed"):  # no run of the checks, or the tube part short
        error = NoTubeFoundError(no_tube_message(run.exact_terms, run.rho_exact, objective,
                                                 report.epochs, stopped, net=net,
                                                 certification=report.certification, warm=warm,
                                                 plan_failed=plan_failed))
        error.report = report  # type: ignore[attr-defined]
        raise error
    return net, report


class _Run:
    """The state of one training run (network, optimiser, history) across its rounds."""

    def __init__(self, net: TubeNet, objective: TubeObjective, weights: dict[str, float],
                 learning_rate: float, patience: int, temperature: float, decay: float) -> None:
        self.net, self.objective, self.weights = net, objective, weights
        self.opt = Adam(net.parameters(), lr=learning_rate)
        # halve the step when the exact loss plateaus: hinges then settle at exactly zero
        self.plateau = ReduceOnPlateau(self.opt, factor=0.5, patience=max(1, patience // 5),
                                       threshold=1e-3)
        self.patience, self.temperature, self.decay = patience, temperature, decay
        self.epoch = 0
        self.history: list[dict[str, float]] = []
        self.snapshots: list[dict[str, Any]] = []
        self.exact_terms: dict[str, float] = {}
        self.rho_exact = -math.inf
        self.certification: dict[str, Any] = {}
        self.lr0 = learning_rate

    def fresh_step(self) -> None:
        """The first learning rate and a new plateau schedule, for a target that moved."""
        self.opt.lr = self.lr0
        self.plateau = ReduceOnPlateau(self.opt, factor=0.5, patience=max(1, self.patience // 5),
                                       threshold=1e-3)

    def stalled(self) -> bool:
        """Whether a loss term is still positive."""
        return any(v > 0 for v in self.exact_terms.values())

    def epochs(self, count: int, bar: Progress, soft: bool = True) -> str:
        """Up to ``count`` epochs (the smooth robustness first when ``soft``), until every hinge is
        zero or the loss stops improving; why it stopped."""
        objective, weights, net, opt = self.objective, self.weights, self.net, self.opt
        best, stall, first = math.inf, 0, self.epoch
        stopped = f"training.max_epochs = {count} was reached"
        for epoch in range(first + 1, first + count + 1):
            self.epoch = epoch
            temp = self.temperature * (self.decay ** epoch) if soft else 0.0
            temp = temp if temp > 1e-3 else 0.0
            opt.zero_grad(set_to_none=True)
            terms, rho = objective.terms(net, temp)
            loss = sum(float(weights[k]) * v for k, v in terms.items())
            if temp:
                # the exact loss decides when to stop; during the smooth phase check it only every
                # few epochs, or when the smooth loss itself is already zero
                if epoch % EXACT_EVERY and float(loss.detach()) > 0:
                    loss.backward()
                    opt.step()
                    continue
                with torch.no_grad():
                    exact, rho_e = objective.terms(net, 0.0)
            else:
                exact, rho_e = terms, rho
            self.exact_terms = {k: float(v.detach()) for k, v in exact.items()}
            self.rho_exact = float(rho_e.detach())
            total = sum(float(weights[k]) * v for k, v in self.exact_terms.items())
            self.history.append({"epoch": epoch, "loss": total, "robustness": self.rho_exact,
                                 **self.exact_terms})
            if epoch % SNAPSHOT_EVERY < EXACT_EVERY and (
                    not self.snapshots or self.snapshots[-1]["epoch"] < epoch - EXACT_EVERY):
                self.snapshots.append(_snapshot(net, epoch))
            bar.set(epoch - first, f"loss {total:.3g}, worst robustness {self.rho_exact:+.4f}")
            if total == 0.0:
                bar.finish()  # converged before max_epochs: the bar ends full
                break
            if not temp:
                self.plateau.step(total)
            if total < best * (1 - 1e-3):
                best, stall = total, 0
            elif not temp:
                stall += 1
                if stall >= self.patience:
                    stopped = "the loss stopped improving"
                    break
            loss.backward()
            opt.step()
        bar.set(self.epoch - first)
        return stopped

    def report(self, t0: float, before: TrainReport | None) -> TrainReport:
        """The run's report (after the quick attempt's, when there was one)."""
        history, snapshots, epoch = self.history, self.snapshots + [_snapshot(self.net, self.epoch)], \
            self.epoch
        if before is not None:  # the quick attempt's epochs and log come first
            offset = before.epochs
            history = before.history + [{**h, "epoch": h["epoch"] + offset} for h in history]
            snapshots = before.snapshots + [{**s, "epoch": s["epoch"] + offset} for s in snapshots]
            epoch += offset
        return TrainReport(epoch, time.perf_counter() - t0, self.exact_terms, self.rho_exact,
                           self.objective.eta_hat, self.objective.lipschitz, history, snapshots,
                           self.certification)


def _certify(run: _Run, spec: ir.Spec, case: CaseConfig, max_epochs: int, progress: bool,
             stream: Any) -> tuple[TubeNet, str]:
    """Run the verifier's checks on the trained tube (:mod:`pinstt.tube.trainer_checks`); while one
    falls short, raise its training target by the shortfall and a margin and train on, for at
    most ``training.certify_rounds`` rounds. Returns the tube to write and why training stopped;
    ``run.certification`` records every round and whether the tube part ("passed") and the
    tracking part ("tracking") hold. A tube whose tube part holds but whose tracking part still
    falls short when the rounds run out is returned (verify reports the tracking part)."""
    from pinstt.tube import trainer_checks

    rounds = int(case.training["certify_rounds"])
    log: list[dict[str, Any]] = []
    run.certification = {"rounds": log, "passed": False, "tracking": None}
    best: dict[str, torch.Tensor] | None = None  # the last tube whose tube part held
    stopped = "the verifier's checks pass"
    for k in range(rounds + 1):
        started = time.perf_counter()
        verification, short = trainer_checks.candidate_checks(run.net, spec, case)
        tube_ok = verification.passed and not trainer_checks.shortfalls(verification, "tube")
        entry: dict[str, Any] = {"epoch": run.epoch, "tube_part": tube_ok,
                                 "seconds": round(time.perf_counter() - started, 3),
                                 "short": [{"check": s.name, "part": s.check.part,
                                            "margin": _finite(s.check.margin),
                                            "by": _finite(s.amount)} for s in short]}
        log.append(entry)
        if tube_ok:
            run.certification["passed"] = True
            best = {n: v.detach().clone() for n, v in run.net.state_dict().items()}
        if not short:
            run.certification["tracking"] = True if trainer_checks.proof_applies(case) else None
            return run.net, stopped
        movable = [(s, trainer_checks.target_of(s)) for s in short]
        movable = [(s, t) for s, t in movable if t is not None]
        if k == rounds or not movable:
            why = (f"training.certify_rounds = {rounds} rounds were used" if movable else
                   f"{short[0].name} has no training target")
            return _after_rounds(run, best, short, why, progress, stream)
        steps: dict[str, tuple[float, str]] = {}  # per target, the largest step asked
        for s, target in movable:
            steps[target] = max(steps.get(target, (0.0, "")),
                                (trainer_checks.step(s, case), s.name))
        raised = []
        for target, (amount, name) in steps.items():
            before, after = run.objective.move_target(run.net, target, amount)
            raised.append({"check": name, "target": target, "from": before, "to": after})
        entry["raised"] = raised
        if progress:
            print("train: the verifier's check " + "; ".join(s.describe() for s in short)
                  + "; training on with "
                  + ", ".join(f"{r['target']} target {r['from']:.6g} -> {r['to']:.6g}"
                              for r in raised), file=stream)
        run.fresh_step()
        with Progress(max_epochs, "train", unit="epoch", enabled=progress, stream=stream) as bar:
            stopped = run.epochs(max_epochs, bar, soft=False)
        if run.stalled() and not run.objective.rates_within_half_margin(run.net,
                                                                         run.exact_terms):
            return _after_rounds(run, best, short, f"the raised targets were not met "
                                 f"({_positive(run.exact_terms)} left; {stopped})", progress,
                                 stream)
    return run.net, stopped  # not reached


def _after_rounds(run: _Run, best: dict[str, torch.Tensor] | None,
                  short: list[Any], why: str, progress: bool, stream: Any) -> tuple[TubeNet, str]:
    """The tube to write once the rounds end with a check short: the last one whose tube part
    held (its tracking part then stays as verify will report it), else none (certification
    'passed' stays False: no tube found)."""
    run.certification["left"] = [s.describe() for s in short]
    run.certification["why"] = why
    if best is None:
        return run.net, why
    run.net.load_state_dict(best)
    with torch.no_grad():  # the terms of the tube that is written (against the raised targets)
        terms, rho = run.objective.terms(run.net, 0.0)
    run.exact_terms, run.rho_exact = {k: float(v) for k, v in terms.items()}, float(rho)
    run.certification["tracking"] = False
    if progress:
        print(f"train: the tube part is certified, the tracking part is not ({why}; "
              f"{'; '.join(run.certification['left'])}); verify reports it", file=stream)
    return run.net, why


SNAPSHOT_EVERY = 50
EXACT_EVERY = 5


def _snapshot(net: TubeNet, epoch: int, points: int = 101) -> dict[str, Any]:
    """The tube at ``points`` times, for the training log."""
    with torch.no_grad():
        t = torch.linspace(0.0, net.t_final, points, dtype=net.c_scale.dtype)
        c, r, _, _ = net(t)
    return {"epoch": epoch, "t": t.tolist(), "c": c.tolist(), "r": r.tolist()}


def term_targets(obj: TubeObjective, terms: dict[str, float], rho: float) -> dict[str, str]:
    """For each loss term: what it measures against the target training held it to."""
    keep = 1.0 - float(obj.case.tube["rate_margin"])
    targets = {
        "robustness": f"the worst-case robustness lower bound {rho:+.4g} must reach delta"
                      f"{' - eta_hat' if obj.eta_hat else ''} = {obj.delta - obj.eta_hat:.4g} m "
                      f"(short by {terms.get('robustness', 0.0):.4g} in all)",
        "speed": f"each agent's ||dc_i/dt|| must stay within (1 - rate_margin)·L_c = "
                 f"{keep:g}·{obj.l_c:g} = {obj.speed_limit:.4g} m/s (mean + largest excess "
                 f"{terms.get('speed', 0.0):.3g} m/s)",
        "radius_rate": f"|dr/dt| must stay within (1 - rate_margin)·L_r = {keep:g}·{obj.l_r:g} = "
                       f"{obj.rate_limit:.4g} m/s (mean + largest excess "
                       f"{terms.get('radius_rate', 0.0):.3g})",
        "radius": f"r must stay within [r_min, r_max] = [{obj.r_min:g}, "
                  f"{'none' if obj.r_max is None else f'{float(obj.r_max):g}'}] m (mean excess "
                  f"{terms.get('radius', 0.0):.3g} m)",
        "start": f"||x0 - c(0)|| must be at most {obj.start_fraction:.3g}·r(0) - start_margin "
                 f"({obj.start_margin:g} m) (short by {terms.get('start', 0.0):.3g} m)",
        "tracking": f"the tube's reference rate and velocity must stay within (1 - rate_margin) "
                    f"= {keep:g} of the drift budget and of the velocity limit the tracking proof "
                    f"allows (mean excess {terms.get('tracking', 0.0):.3g}; 'pinstt design' prints "
                    "the budget)",
        "start_velocity": "the tube's initial reference velocity must be within p_v/2 = "
                          + (f"{obj.start_velocity[2].tolist()}" if obj.start_velocity else "-")
                          + f" m/s of the robot's (excess {terms.get('start_velocity', 0.0):.3g})",
    }
    return {k: targets[k] for k in terms if k in targets}


#: the settings that change what each term asks of the tube, or how hard training tries
TERM_SETTINGS = {
    "robustness": "tube.delta, tube.r_min, training.warm_start (plan or waypoints), "
                  "training.learning_rate / soft_temperature",
    "speed": "tube.L_c (within the robot's velocity limit), tube.rate_margin",
    "radius_rate": "tube.L_r, tube.rate_margin",
    "radius": "tube.r_min, tube.r_max",
    "start": "tube.start_margin, system.initial_state"
             ", controller.kappa (the feedforward law allows e_x(0) <= 1/kappa)",
    "tracking": "system.torque_limit / velocity_limit, controller.p_v / q_v / mu_v / kappa, "
                "tube.r_min (see 'pinstt design')",
    "start_velocity": "controller.p_v, system.initial_velocity",
}


def no_tube_message(terms: dict[str, float], rho: float, obj: TubeObjective, epochs: int,
                    stopped: str, *, net: TubeNet | None = None,
                    certification: dict[str, Any] | None = None, warm: Any = None,
                    plan_failed: bool = False) -> str:
    """The 'no tube found' message: each positive term, its target, the settings to change; the
    verifier's check still short (when training's own run of it decided); where robustness is
    worst and the speed the task needs, when robustness is what is short. The planner is
    advised only where it was not tried."""
    positive = sorted((k for k, v in terms.items() if v > 0), key=lambda k: -terms[k])
    targets = term_targets(obj, terms, rho)
    settings = dict(TERM_SETTINGS)
    if plan_failed or warm == "plan":
        settings["robustness"] = settings["robustness"].replace("(plan or waypoints)",
                                                                "(waypoints)")
    lines = [f"  {k} = {terms[k]:.3g}: {targets.get(k, 'positive')}; change {settings.get(k, '-')}"
             for k in positive]
    left = (certification or {}).get("left")
    if left:
        head = (f"no tube found: after {epochs} epochs and {len(certification['rounds'])} run(s) "
                f"of the verifier's checks ({certification.get('why')}), still short:\n"
                + "\n".join(f"  {x}" for x in left)
                + ("\nloss terms still positive against the raised targets:\n" if lines else ""))
    else:
        head = (f"no tube found: training ended after {epochs} epochs ({stopped}) with "
                f"{len(positive)} loss term(s) still positive:\n")
    why: list[str] = []
    robustness_short = "robustness" in positive or any(
        x.startswith(("stl ", "falsification ")) for x in left or [])
    if net is not None and robustness_short:
        from pinstt.tube.diagnose import speed_explanations, worst_part

        why.append(worst_part(net, obj.spec, obj.case, obj.coll.t, obj.coll.spacing).describe())
        why.extend(speed_explanations(obj.spec, obj.case, obj.speed_limit))
    advice = "let training try longer (training.max_epochs, training.patience)"
    if plan_failed:
        advice += ("; the planner found no plan for this task, so a plan is no way out here: "
                   "give training.warm_start waypoints")
    elif warm is None:
        advice += " or start from a plan (training.warm_start: plan)"
    return (head + "\n".join(lines) + "".join(f"\n{w}" for w in why)
            + "\nThis is not a proof that the task is infeasible: the one proof pinstt has, the "
            "reachability bound, does not exclude it. Change the settings named above, or "
            + advice + ".")
