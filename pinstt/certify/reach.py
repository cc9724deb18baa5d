"""The reachability bound: a proof that no signal within a speed limit can satisfy the task.

A signal that starts at x0 and whose every agent moves at most ``rate`` (m/s, 2-norm) stays in
the balls ``B(x0_i, rate t)``; the interval robustness of those balls (inflated over each grid
cell, so the grid value bounds continuous time) has an upper end ``hi`` that bounds the
robustness of every such signal. ``hi < 0`` proves the task infeasible at that speed: this is
the only infeasibility proof pinstt gives (exit 3). numpy only.
"""

from __future__ import annotations

import numpy as np

from pinstt.stl import ir
from pinstt.stl.tube_bounds import tube_robustness


def reach_upper_bound(spec: ir.Spec, x0: np.ndarray, rate: float | np.ndarray, t: np.ndarray,
                      spacing: float) -> float:
    """An upper bound of the robustness of every signal from ``x0`` whose agents move at most
    ``rate`` (a scalar, or one per agent), on the grid ``t`` of step ``spacing``."""
    agents = spec.layout.n_agents
    rates = np.broadcast_to(np.asarray(rate, dtype=float), (agents,))
    c = np.broadcast_to(np.asarray(x0, dtype=float), (t.size, x0.size))
    reach = (np.asarray(t, dtype=float)[:, None] + spacing / 2) * rates[None, :]
    return float(tube_robustness(spec, c, reach, spacing).hi)
