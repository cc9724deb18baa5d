"""First-order Taylor models in one variable ``d`` with ``|d| <= rho``: ``x0 + x1 d + [-e, e]``.

They keep the correlation with the input that interval arithmetic loses, so products of
quantities that move together stay tight to second order in the cell width.
"""

from __future__ import annotations

import numpy as np

from pinstt.intervals.roundoff import EPS, PAD, dot_gamma


TM = tuple[np.ndarray, np.ndarray, np.ndarray]  # (x0, x1, e): x in x0 + x1 d + [-e, e]


def tm_range(tm: TM, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval enclosure of a Taylor model."""
    x0, x1, e = tm
    u = np.abs(x1) * rho + e
    u = u + EPS * (np.abs(x0) + u)
    return x0 - u, x0 + u


def tm_affine(tm: TM, w: np.ndarray, b: np.ndarray | None, rho: np.ndarray) -> TM:
    """Taylor model of ``x @ w.T + b`` (exact up to round-off, which goes into ``e``)."""
    x0, x1, e = tm
    aw = np.abs(w).T
    z0 = x0 @ w.T
    z1 = x1 @ w.T
    ez = e @ aw
    mag = (np.abs(x0) + np.abs(x1) * rho) @ aw + ez
    if b is not None:
        z0 = z0 + b
        mag = mag + np.abs(b)
    return z0, z1, ez + dot_gamma(w.shape[1]) * mag


def tm_mul(a: TM, b: TM, rho: np.ndarray) -> TM:
    """Product of two Taylor models; the d^2 and error cross terms go into the remainder."""
    a0, a1, ea = a
    b0, b1, eb = b
    q = a1 * b1  # coefficient of d^2, with d^2 in [0, rho^2]: centre it
    half = 0.5 * q * rho * rho
    x0 = a0 * b0 + half
    x1 = a0 * b1 + a1 * b0
    e = (np.abs(half) + np.abs(a0) * eb + np.abs(b0) * ea
         + (np.abs(a1) * eb + np.abs(b1) * ea) * rho + ea * eb)
    e = e + PAD * (1.0 + np.abs(x0) + np.abs(x1) * rho + e)
    return x0, x1, e


def tm_scale(tm: TM, s: np.ndarray | float, offset: np.ndarray | float = 0.0) -> TM:
    """Taylor model of ``offset + s * x``."""
    x0, x1, e = tm
    y0 = offset + s * x0
    return y0, s * x1, np.abs(s) * e + PAD * (1.0 + np.abs(y0) + np.abs(s * x1))


def tm_function(f0: np.ndarray, f1: np.ndarray, z: TM, rho: np.ndarray,
                slope_lo: np.ndarray, slope_hi: np.ndarray, sup_f2: float) -> TM:
    """Taylor model of ``f(z)`` given ``f(z0)``, ``f'(z0)`` and the range of ``f'`` over z.

    The remainder is the smaller of the mean-value bound ``max|f'(xi) - f'(z0)| * u`` and the
    Lagrange bound ``sup|f''| u^2 / 2``, where ``u`` bounds ``|z - z0|``.
    """
    z0, z1, ez = z
    u = np.abs(z1) * rho + ez
    w = np.maximum(slope_hi - f1, f1 - slope_lo)
    rem = np.minimum(w * u, 0.5 * sup_f2 * u * u)
    x1 = f1 * z1
    e = np.abs(f1) * ez + rem
    return f0, x1, e + PAD * (1.0 + np.abs(f0) + np.abs(x1) * rho + e)


def tm_pick(first: TM, zero: TM) -> TM:
    """Elementwise, the first-order model unless its remainder exceeds the zeroth-order width.

    Both are sound. The first-order model keeps the correlation with the input (which makes
    products with it second-order tight), so it wins unless its remainder is larger than the
    whole range of the zeroth-order one (wide cells, where the Lagrange term blows up).
    """
    take = first[2] <= zero[2]
    return tuple(np.where(take, x, y) for x, y in zip(first, zero))  # type: ignore[return-value]
