"""Independent falsification of a certified tube: a separate code path from the certificate.

Draws random signals that stay in the tube — at dense times between the grid points, on the
ball boundaries or inside, with directions that switch at random — and evaluates their
*point* robustness (not the interval bounds) on the dense grid; it also samples the network's
rates and radius at random times. A certified tube must never show a violation here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.certify.bounds import evaluate, net_params
from pinstt.certify.params import Network
from pinstt.stl import ir
from pinstt.stl.semantics import robustness



@dataclass
class Falsification:
    """Worst values found: robustness of sampled signals, rates and radius at random times."""

    signals: int
    min_robustness: float
    max_speed: float
    max_radius_rate: float
    min_radius: float
    violations: list[str]

    def as_json(self) -> dict[str, Any]:
        return {"signals": self.signals, "min_robustness": self.min_robustness,
                "max_speed": self.max_speed, "max_radius_rate": self.max_radius_rate,
                "min_radius": self.min_radius, "violations": self.violations,
                "passed": not self.violations}


def falsify(net: Network, spec: ir.Spec, *, grid_spacing: float, l_c: float, l_r: float,
            r_min: float, signals: int = 64, refine: int = 5, seed: int = 0) -> Falsification:
    """Search for a signal in the tube violating ``spec``, or a rate/radius violation."""
    rng = np.random.default_rng(seed)
    params = net_params(net)
    dt = grid_spacing / refine
    t = np.arange(int(round(spec.horizon / dt)) + 1) * dt
    c, r, _, _ = evaluate(params, t)
    n = spec.layout.dim
    worst = np.inf
    batch = 16
    for start in range(0, signals, batch):
        m = min(batch, signals - start)
        # a direction per sample, held for a random number of samples (switching signals)
        dirs = rng.normal(size=(m, t.size, n))
        hold = rng.integers(1, 4 * refine, size=m)
        for k in range(m):
            idx = (np.arange(t.size) // hold[k]) * hold[k]
            dirs[k] = dirs[k, idx]
        # every agent anywhere in its own ball B(c_i(t), r(t)), mostly on its boundary
        k_agents = spec.layout.n_agents
        dirs = dirs.reshape(m, t.size, k_agents, n // k_agents)
        dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
        frac = np.where(rng.random((m, 1, 1, 1)) < 0.7, 1.0, rng.random((m, t.size, k_agents, 1)))
        x = c[None] + ((frac * r[None, :, None, None]) * dirs).reshape(m, t.size, n)
        worst = float(np.minimum(worst, np.min(robustness(spec, x, dt))))  # NaN propagates
    times = rng.uniform(0.0, spec.horizon, size=20000)
    _, rr, dc, dr = evaluate(params, times)
    # L_c bounds each agent's own centre speed
    speed = float(np.max(np.linalg.norm(dc.reshape(dc.shape[0], spec.layout.n_agents, -1), axis=-1)))
    rate = float(np.max(np.abs(dr)))
    rmin = float(np.min(rr))
    # written as "not (ok)" so that a NaN (from NaN/inf weights) counts as a violation
    violations = []
    if not worst > 0:
        violations.append(f"a signal in the tube has robustness {worst:+.4g} <= 0")
    if not speed <= l_c:
        violations.append(f"||dc_i/dt|| of an agent reaches {speed:.4g} > L_c = {l_c:g}")
    if not rate <= l_r:
        violations.append(f"|dr/dt| reaches {rate:.4g} > L_r = {l_r:g}")
    if not rmin >= r_min:
        violations.append(f"r reaches {rmin:.4g} < r_d = {r_min:g}")
    return Falsification(signals, worst, speed, rate, rmin, violations)
