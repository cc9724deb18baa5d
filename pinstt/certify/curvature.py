"""Sound bounds of the tube's second time derivatives (c'' and r'') over time cells.

The tracking proof (:mod:`pinstt.certify.tracking`) needs sup |c''| and sup |r''| on every time
cell: the reference velocity of the feedforward law contains c' and r', so its rate contains
their derivatives. The network's input is one scalar, so plain interval bound propagation (IBP)
of the second-order forward mode is tight on fine cells::

    z = W h + b        dz = W dh        d2z = W d2h
    h' = act(z)        dh' = act'(z) dz d2h' = act''(z) dz^2 + act'(z) d2z

with ``s = 2 t / t_f - 1`` (``ds/dt = 2 / t_f``, ``d2s/dt2 = 0``) and the heads
``c = c_offset + c_scale o``, ``r = r_floor + r_scale softplus(o_r)``, so
``r'' = r_scale (sigmoid'(o_r) do_r^2 + sigmoid(o_r) d2o_r)``. Round-off is covered the same way
as in :mod:`pinstt.certify.bounds` (dot-product factor gamma_n and a few ulps per elementwise
step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinstt.certify.bounds import (_CRIT_PAD, _act, _act2, _act_range, _affine_iv, _mul_iv, _pad,
                                   _scale_iv, _sig_slope_range, _sigmoid, _slope_range,
                                   net_params)
from pinstt.certify.params import Network


_EPS = float(np.finfo(np.float64).eps)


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


def _act2_range(name: str, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range of act'' over [lo, hi]: the ends and every critical point inside."""
    a, b = _act2(name, lo), _act2(name, hi)
    vlo, vhi = np.minimum(a, b), np.maximum(a, b)
    for zc in _CRIT2[name]:
        inside = (lo <= zc) & (hi >= zc)
        val = float(_act2(name, np.array([zc]))[0])
        vlo = np.where(inside, np.minimum(vlo, val - _CRIT_PAD), vlo)
        vhi = np.where(inside, np.maximum(vhi, val + _CRIT_PAD), vhi)
    return _pad(vlo, vhi)


def _sq_iv(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval image of x^2."""
    far = np.maximum(np.abs(lo), np.abs(hi))
    near = np.where((lo <= 0) & (hi >= 0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    return _pad(near * near, far * far)


def _add_iv(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray,
            bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval sum (round-off included)."""
    return _pad(alo + blo, ahi + bhi)


@dataclass(frozen=True)
class CurvatureBounds:
    """Per time cell, bounds valid for every t in ``[t_lo[k], t_hi[k]]``.

    c_lo, c_hi, dc_lo, dc_hi, d2c_lo, d2c_hi: (K, dim). r_lo, r_hi, dr_lo, dr_hi, d2r_lo, d2r_hi:
    (K,).
    """

    t_lo: np.ndarray
    t_hi: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray
    dc_lo: np.ndarray
    dc_hi: np.ndarray
    d2c_lo: np.ndarray
    d2c_hi: np.ndarray
    r_lo: np.ndarray
    r_hi: np.ndarray
    dr_lo: np.ndarray
    dr_hi: np.ndarray
    d2r_lo: np.ndarray
    d2r_hi: np.ndarray

    @property
    def abs_d2c(self) -> np.ndarray:
        """(K, dim) upper bound of |c_i''| per cell."""
        return np.maximum(np.abs(self.d2c_lo), np.abs(self.d2c_hi))

    @property
    def abs_d2r(self) -> np.ndarray:
        """(K,) upper bound of |r''| per cell."""
        return np.maximum(np.abs(self.d2r_lo), np.abs(self.d2r_hi))

    @property
    def abs_dr(self) -> np.ndarray:
        """(K,) upper bound of |r'| per cell."""
        return np.maximum(np.abs(self.dr_lo), np.abs(self.dr_hi))

    @property
    def abs_dc(self) -> np.ndarray:
        """(K, dim) upper bound of |c_i'| per cell."""
        return np.maximum(np.abs(self.dc_lo), np.abs(self.dc_hi))


def curvature_bounds(net: Network, t_lo: np.ndarray,
                     t_hi: np.ndarray) -> CurvatureBounds:
    """Interval bounds of c, c', c'', r, r', r'' over each cell ``[t_lo[k], t_hi[k]]``."""
    p = net_params(net)
    t_lo = np.atleast_1d(np.asarray(t_lo, dtype=np.float64))
    t_hi = np.atleast_1d(np.asarray(t_hi, dtype=np.float64))
    if t_lo.shape != t_hi.shape or t_lo.ndim != 1 or np.any(t_hi < t_lo) \
            or not (np.all(np.isfinite(t_lo)) and np.all(np.isfinite(t_hi))):
        raise ValueError("cells must be finite 1-D arrays with t_lo <= t_hi")
    k = t_lo.shape[0]
    gain = 2.0 / p.t_final
    h = _pad(gain * t_lo.reshape(k, 1) - 1.0, gain * t_hi.reshape(k, 1) - 1.0)
    dh = (np.full((k, 1), gain), np.full((k, 1), gain))
    d2h = (np.zeros((k, 1)), np.zeros((k, 1)))
    act = p.activation
    for w, b in p.hidden:
        z = _affine_iv(*h, w, b)
        dz = _affine_iv(*dh, w, None)
        d2z = _affine_iv(*d2h, w, None)
        slope = _slope_range(act, *z)
        h = _act_range(act, *z)
        dh = _mul_iv(*slope, *dz)
        d2h = _add_iv(*_mul_iv(*_act2_range(act, *z), *_sq_iv(*dz)), *_mul_iv(*slope, *d2z))
    o = _affine_iv(*h, p.head_w, p.head_b)
    do = _affine_iv(*dh, p.head_w, None)
    d2o = _affine_iv(*d2h, p.head_w, None)
    d = p.dim

    # every scale by a constant takes either sign (a hand-made tube.npz may hold any finite one;
    # pinstt.certify.sanity refuses r_scale <= 0 before a proof, this stays sound regardless)
    c = _scale_iv(p.c_scale, o[0][:, :d], o[1][:, :d], p.c_offset)
    dc = _scale_iv(p.c_scale, do[0][:, :d], do[1][:, :d])
    d2c = _scale_iv(p.c_scale, d2o[0][:, :d], d2o[1][:, :d])
    zr = (o[0][:, d], o[1][:, d])
    dzr = (do[0][:, d], do[1][:, d])
    d2zr = (d2o[0][:, d], d2o[1][:, d])
    sp = _pad(np.logaddexp(0.0, zr[0]), np.logaddexp(0.0, zr[1]))
    r = _scale_iv(p.r_scale, *sp, p.r_floor)
    sig = _pad(_sigmoid(zr[0]), _sigmoid(zr[1]))
    dsig = _pad(*_sig_slope_range(*zr))
    dr_raw = _mul_iv(*sig, *dzr)
    dr = _scale_iv(p.r_scale, *dr_raw)
    d2_raw = _add_iv(*_mul_iv(*dsig, *_sq_iv(*dzr)), *_mul_iv(*sig, *d2zr))
    d2r = _scale_iv(p.r_scale, *d2_raw)
    return CurvatureBounds(t_lo, t_hi, c[0], c[1], dc[0], dc[1], d2c[0], d2c[1], r[0], r[1],
                           dr[0], dr[1], d2r[0], d2r[1])


def evaluate_second(net: Network, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Point values (float64) of c'' (N, dim) and r'' (N,) at times t (N,), for tests and logs."""
    p = net_params(net)
    t = np.asarray(t, dtype=np.float64).reshape(-1, 1)
    gain = 2.0 / p.t_final
    h = gain * t - 1.0
    dh = np.full_like(h, gain)
    d2h = np.zeros_like(h)
    for w, b in p.hidden:
        z, dz, d2z = h @ w.T + b, dh @ w.T, d2h @ w.T
        h, slope = _act(p.activation, z)
        dh, d2h = slope * dz, _act2(p.activation, z) * dz * dz + slope * d2z
    o, do, d2o = h @ p.head_w.T + p.head_b, dh @ p.head_w.T, d2h @ p.head_w.T
    d = p.dim
    s = _sigmoid(o[:, d])
    d2r = p.r_scale * (s * (1.0 - s) * do[:, d] ** 2 + s * d2o[:, d])
    return p.c_scale * d2o[:, :d], d2r


