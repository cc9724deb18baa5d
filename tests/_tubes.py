"""Analytic tubes (centre on a smooth curve, known derivatives) standing in for a TubeModel."""

from __future__ import annotations

import numpy as np


class AnalyticTube:
    """A tube t -> (c, r, dc, dr) with the TubeModel ``evaluate`` signature; counts its calls."""

    def __init__(self, centre, d_centre, radius, d_radius, dim: int, t_final: float) -> None:
        self._c, self._dc, self._r, self._dr = centre, d_centre, radius, d_radius
        self.dim = dim
        self.t_final = t_final
        self.metadata: dict = {}
        self.calls: list[int] = []

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        self.calls.append(t.shape[0])
        return self._c(t), self._r(t), self._dc(t), self._dr(t)


def quadrotor_tube() -> AnalyticTube:
    """3-D tube from [1, 1, 1]: ||dc/dt|| <= 0.95 <= L_c = 1, |dr/dt| <= 0.3 <= L_r = 0.5."""
    def c(t):
        return np.stack([1 + 0.4 * t + 0.5 * np.sin(0.5 * t), 1 + 0.35 * t,
                         1 + 0.3 * np.sin(0.7 * t) + 0.1 * t], axis=-1)

    def dc(t):
        return np.stack([0.4 + 0.25 * np.cos(0.5 * t), 0.35 + 0 * t,
                         0.21 * np.cos(0.7 * t) + 0.1], axis=-1)

    def r(t):
        return 0.45 + 0.15 * np.sin(2.0 * t)

    def dr(t):
        return 0.3 * np.cos(2.0 * t)

    return AnalyticTube(c, dc, r, dr, 3, 20.0)


def planar_tube() -> AnalyticTube:
    """2-D tube from [0.5, 0.5] moving at <= 0.08 m/s with radius 0.2 (omnibot-like)."""
    def c(t):
        return np.stack([0.5 + 0.06 * t, 0.5 + 0.5 * np.sin(0.1 * t)], axis=-1)

    def dc(t):
        return np.stack([0.06 + 0 * t, 0.05 * np.cos(0.1 * t)], axis=-1)

    return AnalyticTube(c, dc, lambda t: 0.2 + 0 * t, lambda t: 0 * t, 2, 30.0)


#: The quadrotor case's system and controller sections (paper Sec. 5.2).
QUAD_SYSTEM = {"model": "double_integrator", "dim": 3, "velocity_limit": 2.0,
               "acceleration_limit": 4.0, "initial_state": [1, 1, 1],
               "initial_velocity": [0, 0, 0]}
QUAD_CONTROLLER = {"psi": {"kind": "tanh_cubic", "gain": 5}, "law": "paper", "p_v": 0.4, "q_v": 0.002,
                   "mu_v": 2.0, "a_r_bar": 2.5}
