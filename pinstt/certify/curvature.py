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

from dataclasses import dataclass

import numpy as np

from pinstt.certify.bounds import net_params
from pinstt.certify.params import Network
from pinstt.intervals.activations import (act2_eval, act2_range, act_eval, act_range,
                                          sig_slope_range, sigmoid, slope_range)
from pinstt.intervals.interval import add_iv, affine_iv, magnitude, mul_iv, scale_iv, sq_iv
from pinstt.intervals.roundoff import pad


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
        return magnitude(self.d2c_lo, self.d2c_hi)

    @property
    def abs_d2r(self) -> np.ndarray:
        """(K,) upper bound of |r''| per cell."""
        return magnitude(self.d2r_lo, self.d2r_hi)

    @property
    def abs_dr(self) -> np.ndarray:
        """(K,) upper bound of |r'| per cell."""
        return magnitude(self.dr_lo, self.dr_hi)

    @property
    def abs_dc(self) -> np.ndarray:
        """(K, dim) upper bound of |c_i'| per cell."""
        return magnitude(self.dc_lo, self.dc_hi)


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
    h = pad(gain * t_lo.reshape(k, 1) - 1.0, gain * t_hi.reshape(k, 1) - 1.0)
    dh = (np.full((k, 1), gain), np.full((k, 1), gain))
    d2h = (np.zeros((k, 1)), np.zeros((k, 1)))
    act = p.activation
    for w, b in p.hidden:
        z = affine_iv(*h, w, b)
        dz = affine_iv(*dh, w, None)
        d2z = affine_iv(*d2h, w, None)
        slope = slope_range(act, *z)
        h = act_range(act, *z)
        dh = mul_iv(*slope, *dz)
        d2h = add_iv(*mul_iv(*act2_range(act, *z), *sq_iv(*dz)), *mul_iv(*slope, *d2z))
    o = affine_iv(*h, p.head_w, p.head_b)
    do = affine_iv(*dh, p.head_w, None)
    d2o = affine_iv(*d2h, p.head_w, None)
    d = p.dim

    # every scale by a constant takes either sign (a hand-made tube.npz may hold any finite one;
    # pinstt.certify.sanity refuses r_scale <= 0 before a proof, this stays sound regardless)
    c = scale_iv(p.c_scale, o[0][:, :d], o[1][:, :d], p.c_offset)
    dc = scale_iv(p.c_scale, do[0][:, :d], do[1][:, :d])
    d2c = scale_iv(p.c_scale, d2o[0][:, :d], d2o[1][:, :d])
    zr = (o[0][:, d], o[1][:, d])
    dzr = (do[0][:, d], do[1][:, d])
    d2zr = (d2o[0][:, d], d2o[1][:, d])
    sp = pad(np.logaddexp(0.0, zr[0]), np.logaddexp(0.0, zr[1]))
    r = scale_iv(p.r_scale, *sp, p.r_floor)
    sig = pad(sigmoid(zr[0]), sigmoid(zr[1]))
    dsig = pad(*sig_slope_range(*zr))
    dr_raw = mul_iv(*sig, *dzr)
    dr = scale_iv(p.r_scale, *dr_raw)
    d2_raw = add_iv(*mul_iv(*dsig, *sq_iv(*dzr)), *mul_iv(*sig, *d2zr))
    d2r = scale_iv(p.r_scale, *d2_raw)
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
        h, slope = act_eval(p.activation, z)
        dh, d2h = slope * dz, act2_eval(p.activation, z) * dz * dz + slope * d2z
    o, do, d2o = h @ p.head_w.T + p.head_b, dh @ p.head_w.T, d2h @ p.head_w.T
    d = p.dim
    s = sigmoid(o[:, d])
    d2r = p.r_scale * (s * (1.0 - s) * do[:, d] ** 2 + s * d2o[:, d])
    return p.c_scale * d2o[:, :d], d2r


