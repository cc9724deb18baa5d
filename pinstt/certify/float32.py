"""A sound bound of the float32 evaluation error of the exported tube, over every time cell.

The proofs cover the float64 network; the robot runs the float32 ONNX graph of
:mod:`pinstt.certify.export`. This module bounds, for every t in each cell of ``[0, t_f]``, how far
the float32 outputs (``c32, r32, dc32, dr32`` at ``fl32(t)``) can be from the exact outputs of the
float64 network at ``t``. It follows the graph node by node, carrying for every intermediate
quantity an interval of its exact value over the cell (IBP) and a bound ``E`` of the absolute
error of its computed value:

* weights and constants: the float32 rounding of each one is known exactly (``|w32 - w|``);
* MatMul (+ bias): Higham's bound ``|fl(x.w + b) - (x.w + b)| <= gamma_{n+1} (|x| |w| + |b|)``
  with ``gamma_k = k u / (1 - k u)``, ``u = 2**-24``, valid for any summation order, blocking or
  FMA (so for fused MatMul+Add kernels too);
* Mul / Add / Sub: one rounding each, ``|fl(a o b) - a o b| <= u |a o b|``; Abs, Neg, Relu exact;
* Tanh, Sigmoid, Exp, Log as evaluated by onnxruntime: modelled as accurate to
  ``ABS + REL * |f|`` (FUNC_ACCURACY below, a few times what onnxruntime 1.x's CPU kernels show),
  plus the propagated input error times the supremum of ``|f'|`` over the input interval widened
  by that error. The model is *measured*, not assumed, by :mod:`pinstt.certify.kernels` on every
  float32 input of the range :attr:`Float32Bound.kernel_inputs` records (and widened where the
  installed kernels are less accurate; :func:`pinstt.certify.kernels.measured_bound`);
* the input: ``|fl32(t) - t| <= u |t|``.

Errors of products and sums combine by ``|x^ y^ - x y| <= |x| e_y + |y| e_x + e_x e_y``. All
of this is done in float64; its own round-off is ~1e-16 relative to bounds of ~1e-7, covered by
the final safety factor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pinstt.certify.bounds import net_params
from pinstt.certify.params import Network
from pinstt.intervals.activations import act_range, sig_slope_range, sigmoid, slope_range, softplus
from pinstt.intervals.interval import affine_iv, magnitude, mul_iv
from pinstt.intervals.roundoff import U32, gamma


#: float32 unit round-off.
U = U32
#: Modelled onnxruntime accuracy of the elementwise functions: |f_ort(z) - f(z)| <= ABS + REL |f(z)|
#: (a factor of about 3 above what onnxruntime 1.32's CPU kernels show); every verification
#: measures it on the inputs it needs (pinstt.certify.kernels).
FUNC_ACCURACY: dict[str, tuple[float, float]] = {
    "tanh": (2.0 * U, 16.0 * U),
    "sigmoid": (8.0 * U, 16.0 * U),
    "exp": (0.0, 8.0 * U),
    "log": (0.0, 16.0 * U),
}
#: Relative safety factor on the final bound (float64 round-off of this computation).
SAFETY = 1.0 + 1e-6


@dataclass
class _Q:
    """A quantity of the graph over the cells: exact-value interval [lo, hi], error bound e."""

    lo: np.ndarray
    hi: np.ndarray
    e: np.ndarray

    @property
    def mag(self) -> np.ndarray:
        """Upper bound of the exact value's magnitude."""
        return magnitude(self.lo, self.hi)


def _const(exact: np.ndarray | float, k: int) -> _Q:
    """A float32 constant (broadcast over k cells) and its rounding error from the float64 value."""
    x = np.asarray(exact, dtype=np.float64)
    err = np.abs(x.astype(np.float32).astype(np.float64) - x) + 2.0 ** -53 * np.abs(x)
    shape = (k,) + x.shape
    return _Q(np.broadcast_to(x, shape), np.broadcast_to(x, shape), np.broadcast_to(err, shape))


def _round(q_lo: np.ndarray, q_hi: np.ndarray, e: np.ndarray) -> _Q:
    """A result with propagated error ``e`` plus one float32 rounding of its computed value."""
    mag = magnitude(q_lo, q_hi)
    return _Q(q_lo, q_hi, e + U * (mag + e))


def _add(a: _Q, b: _Q, sign: float = 1.0) -> _Q:
    """``a + sign * b`` with one rounding."""
    if sign > 0:
        lo, hi = a.lo + b.lo, a.hi + b.hi
    else:
        lo, hi = a.lo - b.hi, a.hi - b.lo
    return _round(lo, hi, a.e + b.e)


def _mul(a: _Q, b: _Q) -> _Q:
    """``a * b`` (elementwise, broadcasting) with one rounding."""
    lo, hi = mul_iv(a.lo, a.hi, b.lo, b.hi)
    return _round(lo, hi, a.mag * b.e + b.mag * a.e + a.e * b.e)


def _affine(x: _Q, w64: np.ndarray, b64: np.ndarray | None) -> _Q:
    """``x @ w + b`` (w: (n, m) or (n,), the float64 values whose float32 rounding the graph holds)."""
    vec = w64.ndim == 1
    w = w64.reshape(w64.shape[0], -1)
    w32 = w.astype(np.float32).astype(np.float64)
    dw = np.abs(w32 - w) + 2.0 ** -53 * np.abs(w)
    aw32 = np.abs(w32)
    n = w.shape[0]
    lo, hi = affine_iv(x.lo, x.hi, w.T, None if b64 is None else np.asarray(b64).reshape(-1))
    e = x.e @ aw32 + x.mag @ dw
    size = (x.mag + x.e) @ aw32
    terms = n
    if b64 is not None:
        bq = _const(np.asarray(b64, dtype=np.float64).reshape(-1), 1)
        e = e + bq.e[0]
        size = size + np.abs(bq.hi[0]) + bq.e[0]
        terms += 1
    e = e + gamma(terms, U) * size
    if vec:
        lo, hi, e = lo[:, 0], hi[:, 0], e[:, 0]
    return _Q(lo, hi, e)


class _Kernels:
    """The kernels' accuracy model and the hull of the computed inputs each one receives."""

    def __init__(self, accuracy: dict[str, tuple[float, float]]) -> None:
        self.accuracy = accuracy
        self.inputs: dict[str, tuple[float, float]] = {}

    def saw(self, name: str, lo: np.ndarray, hi: np.ndarray) -> None:
        """Record that ``name`` receives computed inputs in [lo, hi] (elementwise)."""
        a, b = float(np.min(lo)), float(np.max(hi))
        if name in self.inputs:
            a, b = min(a, self.inputs[name][0]), max(b, self.inputs[name][1])
        self.inputs[name] = (a, b)



def _func(name: str, z: _Q, f_lo: np.ndarray, f_hi: np.ndarray, slope_sup: np.ndarray,
          kernels: _Kernels, inputs: tuple[np.ndarray, np.ndarray] | None = None) -> _Q:
    """``f(z)`` by onnxruntime: the modelled kernel error plus ``sup|f'| * e_z``.

    ``f_lo, f_hi`` bound f over z's exact interval; ``slope_sup`` bounds |f'| over z's interval
    widened by ``e_z`` (where the computed input may lie: recorded in ``kernels``, or
    ``inputs`` where the graph confines it further).
    """
    kernels.saw(name, *(inputs if inputs is not None else (z.lo - z.e, z.hi + z.e)))
    abs_err, rel_err = kernels.accuracy[name]
    prop = slope_sup * z.e
    mag = magnitude(f_lo, f_hi) + prop
    return _Q(f_lo, f_hi, prop + abs_err + rel_err * mag)


def _tanh(z: _Q, kernels: _Kernels) -> _Q:
    """Tanh node."""
    f_lo, f_hi = act_range("tanh", z.lo, z.hi)
    _, s_hi = slope_range("tanh", z.lo - z.e, z.hi + z.e)
    return _func("tanh", z, np.maximum(f_lo, -1.0), np.minimum(f_hi, 1.0), np.minimum(s_hi, 1.0),
                 kernels)


def _sigmoid_q(z: _Q, kernels: _Kernels) -> _Q:
    """Sigmoid node."""
    f_lo, f_hi = sigmoid(z.lo), sigmoid(z.hi)
    _, s_hi = sig_slope_range(z.lo - z.e, z.hi + z.e)
    return _func("sigmoid", z, f_lo, f_hi, np.minimum(s_hi, 0.25) * (1.0 + 1e-12), kernels)


@dataclass(frozen=True)
class Float32Bound:
    """Per-cell bounds of the float32 model's error against the float64 network.

    ``cover[k]`` bounds ``||c32 - c||_2 + |r32 - r|`` and ``rates[k]`` bounds
    ``max(max_i |dc32_i - dc_i|, |dr32 - dr|)`` for every t in ``[t_lo[k], t_hi[k]]``.
    """

    t_lo: np.ndarray
    t_hi: np.ndarray
    cover: np.ndarray
    rates: np.ndarray
    #: {kernel: (lo, hi)}: every computed input each elementwise kernel can receive lies here
    kernel_inputs: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: the kernels' accuracy (ABS, REL) the bound was computed with
    accuracy: dict[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def worst(self) -> float:
        """The largest of both bounds over all cells."""
        return float(max(np.max(self.cover), np.max(self.rates)))

    def where(self) -> str:
        """Which bound is largest and in which cell."""
        which, arr = (("centre + radius", self.cover) if np.max(self.cover) >= np.max(self.rates)
                      else ("rates", self.rates))
        k = int(np.argmax(arr))
        return f"{which} in t = [{self.t_lo[k]:.6g}, {self.t_hi[k]:.6g}]"


def float32_error_bound(net: Network, cells: int,
                        accuracy: dict[str, tuple[float, float]] | None = None) -> Float32Bound:
    """Bound the float32 ONNX model's error over ``cells`` equal cells of ``[0, t_final]``, with
    the kernels accurate to ``accuracy`` (default FUNC_ACCURACY; pinstt.certify.kernels measures
    it and calls this with the measured model)."""
    p = net_params(net)
    kernels = _Kernels(dict(FUNC_ACCURACY if accuracy is None else accuracy))
    k = int(cells)
    if k < 1:
        raise ValueError(f"cells must be >= 1, got {cells}")
    edges = np.linspace(0.0, p.t_final, k + 1)
    t_lo, t_hi = edges[:-1], edges[1:]
    col = (k, 1)
    t = _Q(t_lo.reshape(col), t_hi.reshape(col), U * t_hi.reshape(col))  # fl32(t)
    gain = 2.0 / p.t_final
    g = _const(np.array([gain]), k)
    one = _const(np.array([1.0]), k)
    scaled = _mul(t, g)
    h = _add(scaled, one, -1.0)  # s = gain t - 1
    dh: _Q | None = None
    for w, b in p.hidden:  # w: (out, in)
        z = _affine(h, w.T, b)
        dz = _const(gain * w.T[0], k) if dh is None else _affine(dh, w.T, None)
        if dh is None:  # the graph holds fl32(gain * W0^T); the exact value is gain * W0^T
            dz = _Q(dz.lo, dz.hi, dz.e + 2.0 ** -52 * np.abs(dz.hi))
        if p.activation == "tanh":
            a = _tanh(z, kernels)
            slope = _add(one, _mul(a, a), -1.0)
            s_lo, s_hi = slope_range("tanh", z.lo, z.hi)  # tighter exact range of 1 - tanh^2
            slope = _Q(np.maximum(slope.lo, s_lo), np.minimum(slope.hi, s_hi), slope.e)
        else:
            sig = _sigmoid_q(z, kernels)
            a = _mul(z, sig)
            oms = _add(one, sig, -1.0)
            inner = _add(one, _mul(z, oms))
            slope = _mul(sig, inner)
        h, dh = a, _mul(slope, dz)
    if dh is None:  # depth 0: dh/dt of the input is the constant gain
        dh = g
    d = p.dim
    wc = (p.c_scale[:, None] * p.head_w[:d]).T  # (width, dim), as folded by the export
    bc = p.c_offset + p.c_scale * p.head_b[:d]
    c = _affine(h, wc, bc)
    dc = _affine(dh, wc, None)
    zr = _affine(h, p.head_w[d], np.array(p.head_b[d]))
    dzr = _affine(dh, p.head_w[d], None)
    # softplus(z) = relu(z) + log(1 + exp(-|z|))
    az_lo = np.where((zr.lo <= 0) & (zr.hi >= 0), 0.0, np.minimum(np.abs(zr.lo), np.abs(zr.hi)))
    az_hi = zr.mag
    ex_lo, ex_hi = np.exp(-az_hi), np.exp(-az_lo)
    ex_slope = np.minimum(np.exp(-(az_lo - zr.e)), 1.0)  # |exp'(-|z|)| at the computed argument
    # Exp's computed argument is -|fl(z)| <= 0 exactly (Abs and Neg are exact)
    ex = _func("exp", _Q(-az_hi, -az_lo, zr.e), ex_lo, ex_hi, ex_slope, kernels,
               (-az_hi - zr.e, np.minimum(-az_lo + zr.e, 0.0)))
    one1 = _const(1.0, k)
    arg = _add(one1, ex)  # in [1, 2]: |log'| <= 1 there
    tail = _func("log", arg, np.log1p(ex_lo), np.log1p(ex_hi), np.ones_like(ex_lo), kernels)
    relu = _Q(np.maximum(zr.lo, 0.0), np.maximum(zr.hi, 0.0), zr.e)
    sp = _add(relu, tail)
    sp = _Q(softplus(zr.lo), softplus(zr.hi), sp.e)  # exact range of softplus (monotone)
    r_scale, r_floor = _const(p.r_scale, k), _const(p.r_floor, k)
    r = _add(r_floor, _mul(r_scale, sp))
    sg = _sigmoid_q(zr, kernels)
    dr = _mul(_mul(r_scale, sg), dzr)
    cover = (np.sqrt(np.sum(c.e * c.e, axis=1)) + r.e) * SAFETY
    rates = np.maximum(np.max(dc.e, axis=1), dr.e) * SAFETY
    cover = np.where(np.isnan(cover), math.inf, cover)
    rates = np.where(np.isnan(rates), math.inf, rates)
    return Float32Bound(t_lo, t_hi, cover, rates, dict(kernels.inputs), dict(kernels.accuracy))


def float32_cells(horizon: float, grid_spacing: float) -> int:
    """Cells for the float32 bound: two per verification grid cell, at least 256."""
    return int(max(256, min(2_000_000, 2 * np.ceil(horizon / grid_spacing))))

