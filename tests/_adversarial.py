"""An adversarial closed-loop simulator for tests of the tracking proof.

Everything the proof quantifies over is pushed to its edge: the disturbance is bang-bang at the
bound (w_i = +-wbar_i, switched every sub-step by one of STRATEGIES), the mass ratio sits at
either end of its range, and every start lies on the edge of the certificate's start set
(||z(0)|| = z_max in a random direction, e_v(0) at a corner of |e_v| <= e_max). The plant is
integrated exactly (u held per control step, w held per sub-step), the controller reads the
float32 ONNX model the robot runs, and containment in the tube and the funnel is checked at every
sub-step against the float64 network the certificate is about.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.certify.bounds import evaluate, net_params
from pinstt.certify.tracking import TrackingSetup
from pinstt.control.controller import Funnel, TwoStageController
from pinstt.control.loop import Measurement, TubeSample

#: how each rollout picks w_i = +-wbar_i at every sub-step
STRATEGIES = ("away", "toward", "with_error", "against_error", "with_input", "against_input",
              "plus", "minus", "random", "chatter")


@dataclass(frozen=True)
class Outcome:
    """What the adversarial rollouts did (exits count rollouts)."""

    rollouts: int
    tube_exits: int
    funnel_exits: int
    input_violations: int
    min_margin: float
    max_funnel_ratio: float
    max_dv_r_dt: float
    proven_a_r: float
    substeps: int


def controller_for(setup: TrackingSetup) -> TwoStageController:
    """The controller a TrackingSetup describes (the one the proof is about)."""
    return TwoStageController(setup.psi, setup.vbar, setup.taubar,
                              Funnel(setup.p_v, setup.q_v, setup.mu_v), groups=setup.agents,
                              agent_radius=setup.agent_radius, law=setup.law, kappa=setup.kappa)


def float32_tube(params: Any, t: np.ndarray) -> list[np.ndarray]:
    """(c, r, dc, dr) of the exported float32 ONNX graph at t, as the robot reads them."""
    import onnxruntime as ort

    from pinstt.certify.export import _graph
    from pinstt.certify.kernels import session_options

    sess = ort.InferenceSession(_graph(params).SerializeToString(), session_options(),
                                providers=["CPUExecutionProvider"])
    return [a.astype(np.float64) for a in sess.run(None, {"t": t.astype(np.float32)})]


def edge_starts(setup: TrackingSetup, start_set: dict, controller: TwoStageController,
                tube0: TubeSample, n: int, rng: np.random.Generator) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """n starts on the edge of the start set: x(0) at z_max rho(0) from c(0) in a random
    direction per agent, v(0) = v_r(0) + e_max at a random corner (a hair inside both)."""
    k, d = setup.agents, setup.block
    dirs = rng.normal(size=(n, k, d))
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    inside = 1.0 - 1e-9
    x0 = tube0.c[None, :] + (inside * start_set["z_max"] * start_set["rho0"]
                             * dirs).reshape(n, k * d)
    v_r0 = controller.reference(tube0, x0)
    corner = rng.choice([-1.0, 1.0], size=x0.shape)
    return x0, v_r0 + inside * corner * np.asarray(start_set["e_max"])[None, :]


def run(params: Any, setup: TrackingSetup, start_set: dict, proven_a_r: list[float],
        horizon: float, *, per_strategy: int = 2, budget: int = 40_000,
        seed: int = 0) -> Outcome:
    """Roll out every strategy at both mass-ratio ends from edge starts; count the exits.

    ``budget`` caps steps x sub-steps (sub-steps per step: between 2 and 20).
    """
    p = net_params(params)
    dt = setup.dt
    steps = int(round(horizon / dt))
    substeps = int(max(2, min(20, budget // max(steps, 1))))
    h = dt / substeps
    rng = np.random.default_rng(seed)
    ctl = controller_for(setup)
    t = np.arange(steps + 1) * dt
    c32, r32, dc32, dr32 = float32_tube(p, t)
    fine = np.arange(steps * substeps + 1) * h
    c64, r64, dc64, dr64 = evaluate(p, fine)
    sample = lambda i: TubeSample(float(fine[i]), c64[i], float(r64[i]), dc64[i],  # noqa: E731
                                  float(dr64[i]))
    m_lo, m_hi = setup.mass_ratio
    labels = [(s, m) for s in STRATEGIES for m in (m_lo, m_hi) for _ in range(per_strategy)]
    n = len(labels)
    strategy = np.array([STRATEGIES.index(s) for s, _ in labels])
    mass = np.array([m for _, m in labels])[:, None]
    x, v = edge_starts(setup, start_set, ctl, sample(0), n, rng)
    wbar = setup.w_bar[None, :]
    groups, m = setup.agents, x.shape[1]
    min_margin = np.full(n, np.inf)
    funnel = np.zeros(n)
    violations = np.zeros(n, dtype=bool)
    max_dvr = 0.0
    prev_vr = ctl.reference(sample(0), x)

    def check(i: int) -> None:
        nonlocal prev_vr, max_dvr
        tube = sample(i)
        d = (x - tube.c).reshape(n, groups, -1)
        np.minimum(min_margin, np.min(tube.r - np.linalg.norm(d, axis=2), axis=1),
                   out=min_margin)
        v_r = ctl.reference(tube, x)
        np.maximum(funnel, np.max(np.abs(v - v_r) / ctl.funnel.width(tube.t), axis=1),
                   out=funnel)
        if i:
            max_dvr = max(max_dvr, float(np.max(np.abs(v_r - prev_vr))) / h)
        prev_vr = v_r

    check(0)
    for k in range(steps):
        out = ctl(TubeSample(float(t[k]), c32[k], float(r32[k]), dc32[k], float(dr32[k])),
                  Measurement(x, v))
        u = out.u
        violations |= np.any(np.abs(u) > setup.taubar[None, :] * (1 + 1e-12), axis=1)
        e_sign = np.sign(out.e_v)
        u_sign = np.sign(u)
        for j in range(substeps):
            i = k * substeps + j
            away = np.sign(x - c64[i])
            choice = np.stack([away, -away, e_sign, -e_sign, u_sign, -u_sign,
                               np.ones_like(x), -np.ones_like(x),
                               rng.choice([-1.0, 1.0], size=x.shape),
                               np.full_like(x, 1.0 if j % 2 else -1.0)])
            w = wbar * np.where(choice[strategy, np.arange(n)] >= 0, 1.0, -1.0)
            a = u / mass + w
            x = x + v * h + 0.5 * a * h * h
            v = v + a * h
            check(i + 1)
    return Outcome(n, int(np.sum(min_margin <= 0)), int(np.sum(funnel >= 1.0)),
                   int(np.sum(violations)), float(min_margin.min()), float(funnel.max()),
                   max_dvr, float(max(proven_a_r)), substeps)


def setup_and_start(case_path: Any, params: Any) -> tuple[TrackingSetup, dict, list[float], bool]:
    """A shipped case's TrackingSetup (with the proven float32 errors), its certificate's start
    set, proven abar_r and whether tracking is proven."""
    from dataclasses import replace

    from pinstt.certify.tracking import tracking_setup
    from pinstt.certify.verify import verify_tube
    from pinstt.pipeline.preflight import load_case_and_spec

    case, spec = load_case_and_spec(case_path)
    result = verify_tube(params, spec, case)
    f32 = next(c for c in result.checks if c.name == "float32").detail
    setup = replace(tracking_setup(case, spec), tolerance=f32["cover"], rate_tolerance=f32["rates"])
    assert math.isfinite(f32["cover"])
    return (setup, result.tracking["start_set"], result.tracking["a_r_bar_proven"],
            result.tracking_proven and result.passed)
