"""The network's activations (tanh, silu), sigmoid and softplus, their derivatives, and sound
ranges of each over an interval (monotone pieces and tabulated critical points, padded).
"""

from __future__ import annotations

import math

import numpy as np

from pinstt.intervals.interval import abs_range
from pinstt.intervals.roundoff import CRIT_PAD, pad


# silu: minimum of silu(z) and the extrema of silu'(z) (roots of silu'' at z = +-2.39936).
SILU_ZMIN, SILU_VMIN = -1.278464542761073, -0.2784645427610738
SILU_C = 2.399357280515548
SILU_SLOPE_MAX, SILU_SLOPE_MIN = 1.099839320128867, -0.09983932012886691
#: sup |act''| and sup |act'''| over the real line (used only in second-order remainders).
SUP_F2 = {"tanh": 4.0 / (3.0 * math.sqrt(3.0)) + 1e-12, "silu": 0.5 + 1e-12}
SUP_F3 = {"tanh": 2.0 + 1e-12, "silu": 0.3082}
#: sup |sigmoid''| = sqrt(3)/18.
SUP_SIG2 = math.sqrt(3.0) / 18.0 + 1e-12


def sigmoid(z: np.ndarray) -> np.ndarray:
    """Logistic function, overflow-free."""
    out = np.empty_like(z)
    pos = z >= 0
    out[pos] = 1.0 / (1.0 + np.exp(-z[pos]))
    ez = np.exp(z[~pos])
    out[~pos] = ez / (1.0 + ez)
    return out


def softplus(z: np.ndarray) -> np.ndarray:
    """``log(1 + exp(z))``, overflow-free."""
    return np.logaddexp(0.0, z)


def act_eval(name: str, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(act(z), act'(z))`` in float64."""
    if name == "tanh":
        a = np.tanh(z)
        return a, 1.0 - a * a
    sig = sigmoid(z)
    return z * sig, sig * (1.0 + z * (1.0 - sig))


def act2_eval(name: str, z: np.ndarray) -> np.ndarray:
    """``act''(z)`` in float64."""
    if name == "tanh":
        a = np.tanh(z)
        return -2.0 * a * (1.0 - a * a)
    sig = sigmoid(z)
    d1 = sig * (1.0 - sig)
    return d1 * (2.0 + z * (1.0 - 2.0 * sig))


def act_range(name: str, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of the activation over ``[lo, hi]`` (tanh monotone; silu has one minimum)."""
    if name == "tanh":
        return pad(np.tanh(lo), np.tanh(hi))
    alo, _ = act_eval(name, lo)
    ahi, _ = act_eval(name, hi)
    vlo = np.minimum(alo, ahi)
    inside = (lo <= SILU_ZMIN) & (hi >= SILU_ZMIN)
    vlo = np.where(inside, SILU_VMIN - CRIT_PAD, vlo)
    return pad(vlo, np.maximum(alo, ahi))


def slope_range(name: str, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of the activation's derivative over ``[lo, hi]``.

    tanh' = 1 - tanh^2 is even and decreasing in |z|; silu' is increasing on
    [-2.39936, 2.39936] and decreasing outside, so its extrema over an interval are at the
    ends or at those two critical points.
    """
    if name == "tanh":
        near, far = abs_range(lo, hi)
        return pad(1.0 - np.tanh(far) ** 2, 1.0 - np.tanh(near) ** 2)
    _, slo = act_eval(name, lo)
    _, shi = act_eval(name, hi)
    vlo, vhi = np.minimum(slo, shi), np.maximum(slo, shi)
    vlo = np.where((lo <= -SILU_C) & (hi >= -SILU_C), SILU_SLOPE_MIN - CRIT_PAD, vlo)
    vhi = np.where((lo <= SILU_C) & (hi >= SILU_C), SILU_SLOPE_MAX + CRIT_PAD, vhi)
    return pad(vlo, vhi)


def sig_slope_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of sigmoid' = s(1-s) over ``[lo, hi]`` (even, decreasing in |z|)."""
    near, far = abs_range(lo, hi)
    s_far, s_near = sigmoid(far), sigmoid(near)
    return s_far * (1.0 - s_far), s_near * (1.0 - s_near)


def _silu_d3(z: np.ndarray) -> np.ndarray:
    """silu'''(z) = 3 sigmoid'' + z sigmoid'''."""
    s = 1.0 / (1.0 + np.exp(-z))
    s1 = s * (1.0 - s)
    s2 = s1 * (1.0 - 2.0 * s)
    s3 = s1 * (1.0 - 6.0 * s + 6.0 * s * s)
    return 3.0 * s2 + z * s3


def _roots(f, lo: float, hi: float, n: int = 40001) -> list[float]:  # noqa: ANN001
    """Sign changes of ``f`` on a fine grid of [lo, hi], refined by bisection."""
    z = np.linspace(lo, hi, n)
    v = f(z)
    out = []
    for i in np.nonzero(np.sign(v[:-1]) * np.sign(v[1:]) <= 0)[0]:
        a, b = float(z[i]), float(z[i + 1])
        for _ in range(80):
            m = 0.5 * (a + b)
            if np.sign(f(np.array([a]))[0]) * np.sign(f(np.array([m]))[0]) <= 0:
                b = m
            else:
                a = m
        out.append(0.5 * (a + b))
    return sorted(set(round(r, 15) for r in out))


#: critical points of act'' (zeros of act'''): tanh''' = 0 at +-atanh(1/sqrt(3)); silu's found
#: numerically once on [-20, 20] (beyond |z| = 3.44 silu'' is monotone towards 0).
_CRIT2 = {"tanh": [-math.atanh(1.0 / math.sqrt(3.0)), math.atanh(1.0 / math.sqrt(3.0))],
          "silu": _roots(_silu_d3, -20.0, 20.0)}


def act2_range(name: str, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of act'' over [lo, hi]: the ends and every critical point inside."""
    a, b = act2_eval(name, lo), act2_eval(name, hi)
    vlo, vhi = np.minimum(a, b), np.maximum(a, b)
    for zc in _CRIT2[name]:
        inside = (lo <= zc) & (hi >= zc)
        val = float(act2_eval(name, np.array([zc]))[0])
        vlo = np.where(inside, np.minimum(vlo, val - CRIT_PAD), vlo)
        vhi = np.where(inside, np.maximum(vhi, val + CRIT_PAD), vhi)
    return pad(vlo, vhi)
