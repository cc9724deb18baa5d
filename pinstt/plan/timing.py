"""Time parametrisation of a piecewise-linear plan: rest to rest on each segment.

Each segment from q_k to q_{k+1} over [t_k, t_{k+1}] (duration tau) follows the straight line
with a trapezoidal profile of the path parameter s in [0, 1]: constant acceleration for
``T_a = min(kappa, tau / 2)`` seconds, cruise, constant deceleration for ``T_a``. Its peak rate is
``1 / (tau - T_a)``, so axis i moves at most ``|d_i| / (tau - T_a) <= vbar_i`` and accelerates at
most ``|d_i| / (T_a (tau - T_a)) <= abar_i`` whenever ``|d_i| <= vbar_i (tau - kappa)`` and
``kappa >= vbar_i / abar_i`` (the encoding's constraint). Position is C1 (velocity continuous,
zero at every knot), acceleration piecewise constant.
"""

from __future__ import annotations

import numpy as np


def path_parameter(u: np.ndarray, tau: float, kappa: float) -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
    """s, ds/dt, d2s/dt2 of the trapezoidal profile at times ``u`` in [0, tau]."""
    if tau <= 0:
        z = np.zeros_like(u)
        return np.ones_like(u), z, z
    t_a = min(kappa, tau / 2)
    sigma = 1.0 / (tau - t_a)
    alpha = sigma / t_a
    u = np.clip(u, 0.0, tau)
    s = np.where(u < t_a, 0.5 * alpha * u**2,
                 np.where(u < tau - t_a, 0.5 * alpha * t_a**2 + sigma * (u - t_a),
                          1.0 - 0.5 * alpha * (tau - u)**2))
    ds = np.where(u < t_a, alpha * u, np.where(u < tau - t_a, sigma, alpha * (tau - u)))
    dds = np.where(u < t_a, alpha, np.where(u < tau - t_a, 0.0, -alpha))
    return s, ds, dds


def sample(times: np.ndarray, points: np.ndarray, kappa: float,
           t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration (N, dim) of the timed plan at times ``t``."""
    x = np.repeat(points[:1], len(t), axis=0).astype(float)
    v, a = np.zeros_like(x), np.zeros_like(x)
    x[t >= times[-1]] = points[-1]
    for k in range(len(times) - 1):
        t0, t1 = times[k], times[k + 1]
        last = k == len(times) - 2
        sel = (t >= t0) & ((t <= t1) if last else (t < t1))
        if t1 <= t0 or not np.any(sel):
            continue
        s, ds, dds = path_parameter(t[sel] - t0, t1 - t0, kappa)
        d = points[k + 1] - points[k]
        x[sel] = points[k] + s[:, None] * d
        v[sel] = ds[:, None] * d
        a[sel] = dds[:, None] * d
    return x, v, a


def peak_rates(times: np.ndarray, points: np.ndarray, kappa: float) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """Exact per-axis peak |velocity| and |acceleration| of the timed plan (closed form)."""
    d = np.abs(np.diff(points, axis=0))
    vel, acc = np.zeros(points.shape[1]), np.zeros(points.shape[1])
    for k, tau in enumerate(np.diff(times)):
        if not np.any(d[k]):
            continue
        if tau <= 0:  # a move in no time: no finite rate (the encoding never gives one)
            vel, acc = np.full_like(vel, np.inf), np.full_like(acc, np.inf)
            break
        t_a = min(kappa, tau / 2)
        sigma = 1.0 / (tau - t_a)
        vel = np.maximum(vel, d[k] * sigma)
        acc = np.maximum(acc, d[k] * sigma / t_a)
    return vel, acc
