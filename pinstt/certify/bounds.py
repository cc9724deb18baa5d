"""Continuous-time bounds of the tube network over time cells, and the bisection prover.

For every time cell ``[t_lo, t_hi]`` we bound ``c, r, dc/dt, dr/dt`` for *all* t in the cell.
Two sound enclosures are propagated through the network side by side and
intersected at every layer:

* plain interval bound propagation (IBP) of the hidden state ``h`` and of its time derivative
  ``dh`` (monotone pieces of each activation and of its slope, interval products);
* a first-order Taylor model in the single input variable: each quantity is
  ``x0 + x1 * d + [-e, e]`` for ``d = s - s_mid`` in ``[-rho, rho]`` (``s`` the normalised time),
  with remainders from the slope range (mean-value form) or a global bound on the next derivative.

IBP alone over-approximates linearly in the cell width, with a constant that grows with the
product of ``|W|`` over the layers; the Taylor model is exact to first order, so a few
bisections give bounds that are tight to second order in the cell width.

Everything is float64 numpy. Round-off is covered by widening every affine step by the classical
dot-product error bound ``gamma_n * |W| |x|`` and every elementwise step by a few ulps; this is
not directed rounding, but it exceeds the float64 error of these evaluations by orders of
magnitude, and the deployed float32 model has its own tolerance anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

# NetParams and net_params live in the torch-free pinstt.certify.params; re-exported here
from pinstt.certify.params import ACTIVATIONS, NetParams, Network, net_params  # noqa: F401


_EPS = float(np.finfo(np.float64).eps)
#: Elementwise round-off allowance (absolute, scaled by 1 + |value|) after a nonlinear op.
_PAD = 16.0 * _EPS
#: Outward allowance for the tabulated critical values below (they are exact to ~1e-16).
_CRIT_PAD = 1e-12

# silu: minimum of silu(z) and the extrema of silu'(z) (roots of silu'' at z = +-2.39936).
_SILU_ZMIN, _SILU_VMIN = -1.278464542761073, -0.2784645427610738
_SILU_C = 2.399357280515548
_SILU_SLOPE_MAX, _SILU_SLOPE_MIN = 1.099839320128867, -0.09983932012886691

#: sup |act''| and sup |act'''| over the real line (used only in second-order remainders).
_SUP_F2 = {"tanh": 4.0 / (3.0 * math.sqrt(3.0)) + 1e-12, "silu": 0.5 + 1e-12}
_SUP_F3 = {"tanh": 2.0 + 1e-12, "silu": 0.3082}
#: sup |sigmoid''| = sqrt(3)/18.
_SUP_SIG2 = math.sqrt(3.0) / 18.0 + 1e-12

Check = Literal["speed", "radius_rate", "radius_min"]
CHECKS: tuple[str, ...] = ("speed", "radius_rate", "radius_min")


# --------------------------------------------------------------------------------------------
# network parameters and exact float64 evaluation
# --------------------------------------------------------------------------------------------


def _act(name: str, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(act(z), act'(z))`` in float64."""
    if name == "tanh":
        a = np.tanh(z)
        return a, 1.0 - a * a
    sig = _sigmoid(z)
    return z * sig, sig * (1.0 + z * (1.0 - sig))


def _act2(name: str, z: np.ndarray) -> np.ndarray:
    """``act''(z)`` in float64."""
    if name == "tanh":
        a = np.tanh(z)
        return -2.0 * a * (1.0 - a * a)
    sig = _sigmoid(z)
    d1 = sig * (1.0 - sig)
    return d1 * (2.0 + z * (1.0 - 2.0 * sig))


def _sigmoid(z: np.ndarray) -> np.ndarray:
    """Logistic function, overflow-free."""
    out = np.empty_like(z)
    pos = z >= 0
    out[pos] = 1.0 / (1.0 + np.exp(-z[pos]))
    ez = np.exp(z[~pos])
    out[~pos] = ez / (1.0 + ez)
    return out


def _softplus(z: np.ndarray) -> np.ndarray:
    """``log(1 + exp(z))``, overflow-free."""
    return np.logaddexp(0.0, z)


def evaluate(net: Network, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                              np.ndarray, np.ndarray]:
    """Exact float64 evaluation of the network (same formula as ``TubeNet.forward``).

    Parameters
    ----------
    net : the network (or its extracted parameters).
    t : (N,) times.

    Returns
    -------
    c : (N, dim); r : (N,); dc : (N, dim); dr : (N,)
    """
    p = net_params(net)
    t = np.asarray(t, dtype=np.float64).reshape(-1, 1)
    h = (2.0 / p.t_final) * t - 1.0
    dh = np.full_like(h, 2.0 / p.t_final)
    for w, b in p.hidden:
        z = h @ w.T + b
        dz = dh @ w.T
        h, slope = _act(p.activation, z)
        dh = slope * dz
    o = h @ p.head_w.T + p.head_b
    do = dh @ p.head_w.T
    c = p.c_offset + p.c_scale * o[:, : p.dim]
    dc = p.c_scale * do[:, : p.dim]
    zr = o[:, p.dim]
    r = p.r_floor + p.r_scale * _softplus(zr)
    dr = p.r_scale * _sigmoid(zr) * do[:, p.dim]
    return c, r, dc, dr


# --------------------------------------------------------------------------------------------
# interval helpers
# --------------------------------------------------------------------------------------------


def _pad(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Widen an interval by the elementwise round-off allowance."""
    return lo - _PAD * (1.0 + np.abs(lo)), hi + _PAD * (1.0 + np.abs(hi))


def _gamma(n: int) -> float:
    """Dot-product round-off factor for ``n`` terms (with a safety factor of 2)."""
    return 2.0 * (n + 2) * _EPS / (1.0 - (n + 2) * _EPS)


def _affine_iv(lo: np.ndarray, hi: np.ndarray, w: np.ndarray,
               b: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Interval image of ``x @ w.T + b`` (centre-radius form, round-off included)."""
    mid = 0.5 * (lo + hi)
    rad = 0.5 * (hi - lo) + _EPS * (np.abs(lo) + np.abs(hi))
    aw = np.abs(w).T
    zc = mid @ w.T
    zr = rad @ aw
    mag = (np.abs(mid) @ aw) + zr
    if b is not None:
        zc = zc + b
        mag = mag + np.abs(b)
    zr = zr + _gamma(w.shape[1]) * mag
    return zc - zr, zc + zr


def _mul_iv(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray,
            bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval product (round-off included)."""
    p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return _pad(lo, hi)


def _scale_iv(s: np.ndarray | float, lo: np.ndarray, hi: np.ndarray,
              offset: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Interval image of ``offset + s * x`` for a constant ``s`` of either sign."""
    a, b = offset + s * lo, offset + s * hi
    return _pad(np.minimum(a, b), np.maximum(a, b))


def _act_range(name: str, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of the activation over ``[lo, hi]`` (tanh monotone; silu has one minimum)."""
    if name == "tanh":
        return _pad(np.tanh(lo), np.tanh(hi))
    alo, _ = _act(name, lo)
    ahi, _ = _act(name, hi)
    vlo = np.minimum(alo, ahi)
    inside = (lo <= _SILU_ZMIN) & (hi >= _SILU_ZMIN)
    vlo = np.where(inside, _SILU_VMIN - _CRIT_PAD, vlo)
    return _pad(vlo, np.maximum(alo, ahi))


def _slope_range(name: str, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of the activation's derivative over ``[lo, hi]``.

    tanh' = 1 - tanh^2 is even and decreasing in |z|; silu' is increasing on
    [-2.39936, 2.39936] and decreasing outside, so its extrema over an interval are at the
    ends or at those two critical points.
    """
    if name == "tanh":
        near = np.where((lo <= 0.0) & (hi >= 0.0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
        far = np.maximum(np.abs(lo), np.abs(hi))
        return _pad(1.0 - np.tanh(far) ** 2, 1.0 - np.tanh(near) ** 2)
    _, slo = _act(name, lo)
    _, shi = _act(name, hi)
    vlo, vhi = np.minimum(slo, shi), np.maximum(slo, shi)
    vlo = np.where((lo <= -_SILU_C) & (hi >= -_SILU_C), _SILU_SLOPE_MIN - _CRIT_PAD, vlo)
    vhi = np.where((lo <= _SILU_C) & (hi >= _SILU_C), _SILU_SLOPE_MAX + _CRIT_PAD, vhi)
    return _pad(vlo, vhi)


# --------------------------------------------------------------------------------------------
# first-order Taylor models in d = s - s_mid, |d| <= rho
# --------------------------------------------------------------------------------------------

TM = tuple[np.ndarray, np.ndarray, np.ndarray]  # (x0, x1, e): x in x0 + x1 d + [-e, e]


def _tm_range(tm: TM, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval enclosure of a Taylor model."""
    x0, x1, e = tm
    u = np.abs(x1) * rho + e
    u = u + _EPS * (np.abs(x0) + u)
    return x0 - u, x0 + u


def _tm_affine(tm: TM, w: np.ndarray, b: np.ndarray | None, rho: np.ndarray) -> TM:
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
    return z0, z1, ez + _gamma(w.shape[1]) * mag


def _tm_mul(a: TM, b: TM, rho: np.ndarray) -> TM:
    """Product of two Taylor models; the d^2 and error cross terms go into the remainder."""
    a0, a1, ea = a
    b0, b1, eb = b
    q = a1 * b1  # coefficient of d^2, with d^2 in [0, rho^2]: centre it
    half = 0.5 * q * rho * rho
    x0 = a0 * b0 + half
    x1 = a0 * b1 + a1 * b0
    e = (np.abs(half) + np.abs(a0) * eb + np.abs(b0) * ea
         + (np.abs(a1) * eb + np.abs(b1) * ea) * rho + ea * eb)
    e = e + _PAD * (1.0 + np.abs(x0) + np.abs(x1) * rho + e)
    return x0, x1, e


def _tm_scale(tm: TM, s: np.ndarray | float, offset: np.ndarray | float = 0.0) -> TM:
    """Taylor model of ``offset + s * x``."""
    x0, x1, e = tm
    y0 = offset + s * x0
    return y0, s * x1, np.abs(s) * e + _PAD * (1.0 + np.abs(y0) + np.abs(s * x1))


def _tm_function(f0: np.ndarray, f1: np.ndarray, z: TM, rho: np.ndarray,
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
    return f0, x1, e + _PAD * (1.0 + np.abs(f0) + np.abs(x1) * rho + e)


def _tm_pick(first: TM, zero: TM) -> TM:
    """Elementwise, the first-order model unless its remainder exceeds the zeroth-order width.

    Both are sound. The first-order model keeps the correlation with the input (which makes
    products with it second-order tight), so it wins unless its remainder is larger than the
    whole range of the zeroth-order one (wide cells, where the Lagrange term blows up).
    """
    take = first[2] <= zero[2]
    return tuple(np.where(take, x, y) for x, y in zip(first, zero))  # type: ignore[return-value]


def _intersect(lo1: np.ndarray, hi1: np.ndarray, lo2: np.ndarray,
               hi2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intersection of two sound enclosures of the same quantity."""
    return np.maximum(lo1, lo2), np.minimum(hi1, hi2)


# --------------------------------------------------------------------------------------------
# network bounds
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TubeBounds:
    """Enclosures of the tube over K time cells, valid for every t in ``[t_lo[k], t_hi[k]]``.

    Attributes
    ----------
    t_lo, t_hi : (K,) cell ends.
    c_lo, c_hi, dc_lo, dc_hi : (K, dim) bounds of the centre and its time derivative.
    r_lo, r_hi, dr_lo, dr_hi : (K,) bounds of the radius and its time derivative.
    """

    t_lo: np.ndarray
    t_hi: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray
    r_lo: np.ndarray
    r_hi: np.ndarray
    dc_lo: np.ndarray
    dc_hi: np.ndarray
    dr_lo: np.ndarray
    dr_hi: np.ndarray
    #: optional first-order model dc(t) in a + b u + [-e, e], u in [-1, 1]: (a, b, e), each (K, dim)
    dc_model: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def speed_upper(self, groups: int = 1) -> np.ndarray:
        """(K,) upper bound of ``||dc/dt||_2`` per cell (of the fastest agent's block of the
        centre when ``groups`` > 1: each of K agents owns dim / groups axes).

        The smaller of the norm of the per-component max |.| and, with the first-order model,
        ``max(||a + b||, ||a - b||) + ||e||`` (the norm of an affine function of u is convex,
        so its maximum over [-1, 1] is at an end); the latter is tight to second order even
        when the components peak at different times.
        """
        def norm(x: np.ndarray) -> np.ndarray:
            """(K, groups) norms of each agent's block."""
            return np.linalg.norm(x.reshape(x.shape[0], groups, -1), axis=2)

        m = np.maximum(np.abs(self.dc_lo), np.abs(self.dc_hi))
        box = norm(m)
        if self.dc_model is not None:
            a, b, e = self.dc_model
            ends = np.maximum(norm(a + b), norm(a - b))
            pad = _PAD * (1.0 + np.sum(np.abs(a) + np.abs(b), axis=1))[:, None]
            box = np.minimum(box, ends + norm(e) + pad)
        return np.max(box, axis=1) * (1.0 + 8.0 * _EPS)

    def radius_rate_upper(self) -> np.ndarray:
        """(K,) upper bound of ``|dr/dt|`` per cell."""
        return np.maximum(np.abs(self.dr_lo), np.abs(self.dr_hi))


def network_bounds(net: Network, t_lo: np.ndarray, t_hi: np.ndarray) -> TubeBounds:
    """Sound bounds of ``c, r, dc/dt, dr/dt`` over each time cell ``[t_lo[k], t_hi[k]]``.

    Parameters
    ----------
    net : the tube network (or :func:`net_params` of it).
    t_lo, t_hi : (K,) cell ends, ``t_lo <= t_hi``.

    Returns
    -------
    TubeBounds with (K, dim) / (K,) arrays.
    """
    p = net_params(net)
    t_lo = np.atleast_1d(np.asarray(t_lo, dtype=np.float64))
    t_hi = np.atleast_1d(np.asarray(t_hi, dtype=np.float64))
    if t_lo.shape != t_hi.shape or t_lo.ndim != 1:
        raise ValueError(f"t_lo and t_hi must be 1-D of one shape, got {t_lo.shape} and {t_hi.shape}")
    if not (np.all(np.isfinite(t_lo)) and np.all(np.isfinite(t_hi))):
        raise ValueError("cell ends must be finite")
    if np.any(t_hi < t_lo):
        raise ValueError("every cell needs t_lo <= t_hi")
    act = p.activation
    k = t_lo.shape[0]
    gain = 2.0 / p.t_final

    # normalised input s = gain * t - 1 over the cell, as an interval and as a Taylor model
    s_lo, s_hi = _pad(gain * t_lo - 1.0, gain * t_hi - 1.0)
    s_mid = 0.5 * (s_lo + s_hi)
    rho = (0.5 * (s_hi - s_lo) + _EPS * (np.abs(s_lo) + np.abs(s_hi))).reshape(k, 1)
    h_lo, h_hi = s_lo.reshape(k, 1), s_hi.reshape(k, 1)
    h_tm: TM = (s_mid.reshape(k, 1), np.ones((k, 1)), np.zeros((k, 1)))
    dh_lo = dh_hi = np.full((k, 1), gain)
    dh_tm: TM = (np.full((k, 1), gain), np.zeros((k, 1)), np.zeros((k, 1)))

    for w, b in p.hidden:
        # pre-activation and its derivative
        z_tm = _tm_affine(h_tm, w, b, rho)
        z_lo, z_hi = _intersect(*_affine_iv(h_lo, h_hi, w, b), *_tm_range(z_tm, rho))
        dz_tm = _tm_affine(dh_tm, w, None, rho)
        dz_lo, dz_hi = _intersect(*_affine_iv(dh_lo, dh_hi, w, None), *_tm_range(dz_tm, rho))
        # slope range over the z range, widened to contain the Taylor centre z0
        z0 = z_tm[0]
        zw_lo, zw_hi = np.minimum(z_lo, z0), np.maximum(z_hi, z0)
        sl_lo, sl_hi = _slope_range(act, zw_lo, zw_hi)
        # activation
        f0, f1 = _act(act, z0)
        h_tm = _tm_function(f0, f1, z_tm, rho, sl_lo, sl_hi, _SUP_F2[act])
        h_lo, h_hi = _intersect(*_act_range(act, z_lo, z_hi), *_tm_range(h_tm, rho))
        # slope as a Taylor model: first order (Lagrange, sup|f'''|) or the plain slope range
        f2 = _act2(act, z0)
        u = np.abs(z_tm[1]) * rho + z_tm[2]
        g_first: TM = (f1, f2 * z_tm[1],
                       np.abs(f2) * z_tm[2] + 0.5 * _SUP_F3[act] * u * u
                       + _PAD * (1.0 + np.abs(f1) + np.abs(f2 * z_tm[1]) * rho))
        g_zero: TM = (0.5 * (sl_lo + sl_hi), np.zeros_like(f1),
                      0.5 * (sl_hi - sl_lo) + _EPS * (np.abs(sl_lo) + np.abs(sl_hi)))
        g_tm = _tm_pick(g_first, g_zero)
        # derivative dh = act'(z) * dz
        dh_tm = _tm_mul(g_tm, dz_tm, rho)
        dh_lo, dh_hi = _intersect(*_mul_iv(sl_lo, sl_hi, dz_lo, dz_hi), *_tm_range(dh_tm, rho))

    o_tm = _tm_affine(h_tm, p.head_w, p.head_b, rho)
    o_lo, o_hi = _intersect(*_affine_iv(h_lo, h_hi, p.head_w, p.head_b), *_tm_range(o_tm, rho))
    do_tm = _tm_affine(dh_tm, p.head_w, None, rho)
    do_lo, do_hi = _intersect(*_affine_iv(dh_lo, dh_hi, p.head_w, None), *_tm_range(do_tm, rho))
    d = p.dim

    # centre and its derivative
    c_tm = _tm_scale((o_tm[0][:, :d], o_tm[1][:, :d], o_tm[2][:, :d]), p.c_scale, p.c_offset)
    c_lo, c_hi = _intersect(*_scale_iv(p.c_scale, o_lo[:, :d], o_hi[:, :d], p.c_offset),
                            *_tm_range(c_tm, rho))
    dc_tm = _tm_scale((do_tm[0][:, :d], do_tm[1][:, :d], do_tm[2][:, :d]), p.c_scale)
    dc_lo, dc_hi = _intersect(*_scale_iv(p.c_scale, do_lo[:, :d], do_hi[:, :d]),
                              *_tm_range(dc_tm, rho))

    # radius: softplus is monotone
    zr_tm: TM = (o_tm[0][:, d], o_tm[1][:, d], o_tm[2][:, d])
    rho1 = rho[:, 0]
    zr_lo, zr_hi = o_lo[:, d], o_hi[:, d]
    sp_lo, sp_hi = _pad(_softplus(zr_lo), _softplus(zr_hi))
    r_lo, r_hi = _scale_iv(p.r_scale, sp_lo, sp_hi, p.r_floor)

    # radius rate dr = r_scale * sigmoid(zr) * dzr
    sg_lo, sg_hi = _pad(_sigmoid(zr_lo), _sigmoid(zr_hi))
    dzr_tm: TM = (do_tm[0][:, d], do_tm[1][:, d], do_tm[2][:, d])
    z0 = zr_tm[0]
    zw_lo, zw_hi = np.minimum(zr_lo, z0), np.maximum(zr_hi, z0)
    s0 = _sigmoid(z0)
    s1 = s0 * (1.0 - s0)
    ds_lo, ds_hi = _pad(*_sig_slope_range(zw_lo, zw_hi))
    sig_first = _tm_function(s0, s1, zr_tm, rho1, ds_lo, ds_hi, _SUP_SIG2)
    gw_lo, gw_hi = _pad(_sigmoid(zw_lo), _sigmoid(zw_hi))
    sig_zero: TM = (0.5 * (gw_lo + gw_hi), np.zeros_like(s0),
                    0.5 * (gw_hi - gw_lo) + _EPS * (np.abs(gw_lo) + np.abs(gw_hi)))
    sig_tm = _tm_pick(sig_first, sig_zero)
    dr_tm = _tm_scale(_tm_mul(sig_tm, dzr_tm, rho1), p.r_scale)
    iv_lo, iv_hi = _mul_iv(sg_lo, sg_hi, do_lo[:, d], do_hi[:, d])
    dr_lo, dr_hi = _intersect(*_scale_iv(p.r_scale, iv_lo, iv_hi), *_tm_range(dr_tm, rho1))

    return TubeBounds(t_lo=t_lo, t_hi=t_hi, c_lo=c_lo, c_hi=c_hi, r_lo=r_lo, r_hi=r_hi,
                      dc_lo=dc_lo, dc_hi=dc_hi, dr_lo=dr_lo, dr_hi=dr_hi,
                      dc_model=(dc_tm[0], dc_tm[1] * rho, dc_tm[2]))


def _sig_slope_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of sigmoid' = s(1-s) over ``[lo, hi]`` (even, decreasing in |z|)."""
    near = np.where((lo <= 0.0) & (hi >= 0.0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    far = np.maximum(np.abs(lo), np.abs(hi))
    s_far, s_near = _sigmoid(far), _sigmoid(near)
    return s_far * (1.0 - s_far), s_near * (1.0 - s_near)


# --------------------------------------------------------------------------------------------
# the bisection prover
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ProofResult:
    """Outcome of one continuous-time check over ``[0, t_final]``.

    ``proven`` is a sound worst case over the whole horizon (an upper bound for ``speed`` and
    ``radius_rate``, a lower bound of r for ``radius_min``); ``margin`` is positive when it
    meets ``required``. ``observed`` is the worst value met at evaluated points (a point value,
    so ``observed`` and ``proven`` bracket the true worst case). ``status`` is ``"proven"``,
    ``"counterexample"`` or ``"inconclusive"`` (cell budget spent). The final partition is in
    ``cell_lo``, ``cell_hi`` (sorted) with each cell's bound in ``cell_bound``.
    """

    check: str
    passed: bool
    status: str
    required: float
    proven: float
    margin: float
    observed: float
    worst_cell: tuple[float, float]
    counterexample_t: float | None
    cells: int
    cell_lo: np.ndarray = field(repr=False)
    cell_hi: np.ndarray = field(repr=False)
    cell_bound: np.ndarray = field(repr=False)


def _cell_values(check: str, b: TubeBounds, groups: int = 1) -> np.ndarray:
    """(K,) worst bound of the checked quantity per cell."""
    if check == "speed":
        return b.speed_upper(groups)
    if check == "radius_rate":
        return b.radius_rate_upper()
    return b.r_lo


def _point_values(check: str, p: NetParams, t: np.ndarray, groups: int = 1) -> np.ndarray:
    """(N,) checked quantity at points (exact float64 network)."""
    _, r, dc, dr = evaluate(p, t)
    if check == "speed":
        return np.max(np.linalg.norm(dc.reshape(dc.shape[0], groups, -1), axis=2), axis=1)
    if check == "radius_rate":
        return np.abs(dr)
    return r


def prove(net: Network, check: str, limit: float, t_final: float, *,
          max_cells: int = 200_000, tol: float = 0.0, initial_cells: int = 64,
          groups: int = 1) -> ProofResult:
    """Prove a bound on ``[0, t_final]`` by interval bisection, or find a counterexample.

    ``check`` is ``"speed"`` (``||dc/dt||_2 <= limit``), ``"radius_rate"`` (``|dr/dt| <= limit``)
    or ``"radius_min"`` (``r >= limit``). Cells start as a uniform partition of
    ``initial_cells`` cells; a cell whose bound is inconclusive is evaluated at its ends and
    midpoint (a point violating the limit by more than ``tol`` is a counterexample) and else
    bisected, until every cell is proven or the partition would exceed ``max_cells`` cells.
    ``tol`` is an absolute slack on the limit (a cell within ``tol`` of it counts as proven),
    for round-off; ``passed`` is ``margin >= -tol``.
    """
    if check not in CHECKS:
        raise ValueError(f"unknown check {check!r}; expected one of {CHECKS}")
    limit, t_final, tol = float(limit), float(t_final), float(tol)
    if not math.isfinite(limit):
        raise ValueError(f"limit must be finite, got {limit}")
    if not (math.isfinite(t_final) and t_final > 0.0):
        raise ValueError(f"t_final must be positive and finite, got {t_final}")
    if not (math.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tol must be >= 0, got {tol}")
    if int(initial_cells) < 1 or int(max_cells) < int(initial_cells):
        raise ValueError(f"need 1 <= initial_cells <= max_cells, got {initial_cells}, {max_cells}")
    p = net_params(net)
    lower = check == "radius_min"  # r must stay above the limit; others stay below
    sign = -1.0 if lower else 1.0  # work with "value * sign <= limit * sign"
    bar = sign * limit + tol
    min_width = 64.0 * _EPS * t_final

    edges = np.linspace(0.0, t_final, int(initial_cells) + 1)
    active_lo, active_hi = edges[:-1], edges[1:]
    done_lo: list[np.ndarray] = []
    done_hi: list[np.ndarray] = []
    done_val: list[np.ndarray] = []
    n_done = 0
    observed = -math.inf
    status = "proven"
    cex: float | None = None

    while active_lo.size:
        vals = sign * _cell_values(check, network_bounds(p, active_lo, active_hi), groups)
        vals = np.where(np.isnan(vals), math.inf, vals)
        ok = vals <= bar
        done_lo.append(active_lo[ok])
        done_hi.append(active_hi[ok])
        done_val.append(vals[ok])
        n_done += int(ok.sum())
        lo, hi, val = active_lo[~ok], active_hi[~ok], vals[~ok]
        if not lo.size:
            break
        mid = 0.5 * (lo + hi)
        pts = np.concatenate([lo, mid, hi])
        pv = sign * _point_values(check, p, pts, groups)
        observed = max(observed, float(np.max(pv)))
        bad = ~(pv <= bar)  # NaN-safe: a non-finite point value is a counterexample
        if np.any(bad):
            cex = float(pts[int(np.argmax(np.where(bad, pv, -math.inf)))])
            status = "counterexample"
        elif n_done + 2 * lo.size > max_cells or np.any(hi - lo <= min_width):
            status = "inconclusive"
        if status != "proven":
            done_lo.append(lo)
            done_hi.append(hi)
            done_val.append(val)
            break
        active_lo = np.concatenate([lo, mid])
        active_hi = np.concatenate([mid, hi])

    cl, ch, cv = np.concatenate(done_lo), np.concatenate(done_hi), np.concatenate(done_val)
    order = np.argsort(cl, kind="stable")
    cl, ch, cv = cl[order], ch[order], cv[order]
    worst = int(np.argmax(cv))
    proven = sign * float(cv[worst])
    if observed == -math.inf:  # every cell proven at once: sample the cell ends for reference
        observed = float(np.max(sign * _point_values(check, p, np.append(cl, t_final), groups)))
    margin = (proven - limit) if lower else (limit - proven)
    if not math.isfinite(proven) or math.isnan(margin):  # NaN never proves anything
        status = "counterexample" if status == "proven" else status
        margin = -math.inf
    return ProofResult(check=check, passed=status == "proven", status=status, required=limit,
                       proven=proven, margin=margin, observed=sign * observed,
                       worst_cell=(float(cl[worst]), float(ch[worst])), counterexample_t=cex,
                       cells=int(cl.size), cell_lo=cl, cell_hi=ch, cell_bound=sign * cv)
