"""tanh in float32 for the network's activations, with an error bound proven by this module.

The C routine ``pinstt_m_tanh32`` (:data:`C_SOURCE`) computes, for ``a = min(|z|, 9)`` and
``y = -2a``: ``k = round(y / ln2)`` (in [-26, 0]), ``r = (y - k ln2_hi) - k ln2_lo`` (ln2_hi
has 15 bits, so ``k ln2_hi`` is exact), ``p = expm1(r)`` by the degree-8 Taylor polynomial in
Horner form, ``em = 2^k p + (2^k - 1) = e^y - 1`` and ``tanh(a) = -em / (2 + em)``, with z's
sign put back. Each step is float32, branch-free (integer selects), so a compiler vectorises it.

:func:`tanh32_accuracy` proves ``|tanh32(z) - tanh(z)| <= ABS + REL |tanh(z)|`` for every
float32 z: it follows the routine operation by operation over a partition of the inputs (for
each k, cells of the y that can round to that k, finer towards 0), carrying the interval of each
quantity's exact value and a bound of its computed value's error, as
:mod:`pinstt.certify.float32` does for the network (its primitives: one rounding ``u |x|`` per
operation, which also covers an FMA that fuses two), plus ``2**-150`` per operation for
underflow, the Taylor remainder ``e^|r| |r|^9 / 9!``, the constants' own rounding (ln2_lo and
the coefficients against their exact values) and, for ``|z| > 9``, the clamp
(``tanh(|z|) - tanh(9) < 1 - tanh(9)``). The result feeds the tube's float32 bound as the
accuracy of its Tanh (:data:`pinstt.ccode.mathlib.C_FUNC_ACCURACY`).
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext
from functools import lru_cache

import numpy as np

from pinstt.certify.float32 import SAFETY, U, _add, _const, _Q, _round

#: float32 underflow: the absolute error of one rounding in the subnormal range
ETA = 2.0 ** -150
#: the clamp: tanh(9) rounds to 1 - 2**-24 in float32, so |z| > 9 changes nothing but 3e-8
CLAMP = 9.0
#: Taylor degree of expm1(r), |r| <= ln2 / 2
DEGREE = 8
#: |z| up to this (far below any network's pre-activation) is covered by ABS, beyond by REL
TINY = 2.0 ** -100
#: cells of y per k (and binades of y towards 0 for k = 0)
CELLS_PER_K = 48

LN2_HI = float.fromhex("0x1.62e4p-1")
LN2_LO = float(np.float32(1.4286068203094173e-06))  # fl32(ln2 - LN2_HI)
LOG2E = float(np.float32(1.0 / math.log(2.0)))
COEFFS = [1.0 / math.factorial(n) for n in range(DEGREE, 0, -1)]  # 1/8!, ..., 1/1!


def _ln2_lo_exact() -> float:
    """ln2 - LN2_HI to double precision (ln2 to 50 digits)."""
    getcontext().prec = 50
    ln2 = Decimal("0.69314718055994530941723212145817656807550013436026")
    return float(ln2 - Decimal(LN2_HI))


def _c_float(value: float) -> str:
    """The C float literal of fl32(value)."""
    return float(np.float32(value)).hex() + "f"


C_SOURCE = f"""
/* tanh in float32 for the activations: error bound proven in pinstt/ccode/tanh32.py */
static inline float pinstt_m_tanh32(float z)
{{
    const float log2e = {_c_float(LOG2E)};
    const float shift = 0x1.8p+23f;              /* 1.5 * 2^23: rounds to an integer */
    const float ln2_hi = {_c_float(LN2_HI)};     /* 15 bits: k * ln2_hi is exact */
    const float ln2_lo = {_c_float(LN2_LO)};
    const float one = 1.0f, two = 2.0f;
    uint32_t zb, ab, kb, qb;
    float a, y, kf, r, p, scale, em, q;
    memcpy(&zb, &z, sizeof zb);
    ab = zb & 0x7fffffffu;
    ab = ab < 0x41100000u ? ab : 0x41100000u;   /* a = min(|z|, 9) on the bits */
    memcpy(&a, &ab, sizeof a);
    y = -2.0f * a;                              /* exact */
    kf = y * log2e + shift;
    memcpy(&kb, &kf, sizeof kb);
    kf = kf - shift;                            /* k = round(y / ln2), in [-26, 0] */
    r = (y - kf * ln2_hi) - kf * ln2_lo;        /* |r| <= ln2 / 2 */
""" + "".join(
    f"    p = {'p * r + ' if i else ''}{_c_float(c)};{'' if i else '  /* expm1(r), degree 8 */'}\n"
    for i, c in enumerate(COEFFS[:-1])) + f"""    p = p * r + one;
    p = p * r;
    kb = (kb - 0x4B400000u + 127u) << 23;       /* 2^k from k's bits */
    memcpy(&scale, &kb, sizeof scale);
    em = scale * p + (scale - one);             /* e^y - 1 */
    q = (0.0f - em) / (two + em);               /* tanh(a) >= 0 (and +0 at 0) */
    memcpy(&qb, &q, sizeof qb);
    qb = qb | (zb & 0x80000000u);               /* tanh(-a) = -tanh(a) */
    memcpy(&q, &qb, sizeof q);
    return q;
}}
"""


def _exact(value: float, n: int) -> _Q:
    """A float32 constant equal to ``value`` (no rounding), broadcast over n cells; else as
    :func:`pinstt.certify.float32._const` (its float32 and float64 rounding)."""
    if float(np.float32(value)) != value:
        return _const(np.array([value]), n)
    full = np.full((n, 1), value)
    return _Q(full, full, np.zeros((n, 1)))


def _u(q: _Q) -> _Q:
    """``q`` with the underflow term of its rounding added."""
    return _Q(q.lo, q.hi, q.e + ETA)


def _mul(a: _Q, b: _Q) -> _Q:
    """``a * b`` with one rounding; the exact interval padded relatively (its float64 round-off),
    so quantities near 0 keep relative bounds."""
    cands = [a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi]
    lo, hi = np.minimum.reduce(cands), np.maximum.reduce(cands)
    lo, hi = lo - np.abs(lo) * 2.0 ** -52, hi + np.abs(hi) * 2.0 ** -52
    return _round(lo, hi, a.mag * b.e + b.mag * a.e + a.e * b.e)


def _div(n: _Q, d: _Q) -> _Q:
    """``n / d`` with one rounding (d's exact and computed values > 0)."""
    d_min = d.lo - d.e
    if np.any(d_min <= 0.0):
        raise ValueError("the divisor's interval reaches 0")
    cands = [n.lo / d.lo, n.lo / d.hi, n.hi / d.lo, n.hi / d.hi]
    lo, hi = np.minimum.reduce(cands), np.maximum.reduce(cands)
    lo, hi = lo - np.abs(lo) * 2.0 ** -52, hi + np.abs(hi) * 2.0 ** -52
    prop = (n.e + np.maximum(np.abs(lo), np.abs(hi)) * d.e) / d_min
    mag = np.maximum(np.abs(lo), np.abs(hi))
    return _Q(lo, hi, prop + U * (mag + prop) + ETA)


def _cells(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The y cells of one k: every y in [-2 CLAMP, 0] that the routine can round to k."""
    ln2 = math.log(2.0)
    lo = max((k - 0.5) * ln2 * (1 + 1e-6) - 1e-6, -2.0 * CLAMP)
    hi = min((k + 0.5) * ln2 * (1 - 1e-6) + 1e-6 if k < 0 else 0.0, 0.0)
    edges = np.linspace(lo, hi, CELLS_PER_K + 1)
    if k == 0:  # towards y = 0: binades (8 cells each) down to the smallest subnormal, then 0
        top = -(2.0 ** -5)
        binades = -(2.0 ** -np.arange(5.0, 150.0 + 1.0 / 8.0, 1.0 / 8.0))
        edges = np.concatenate([np.linspace(lo, top, CELLS_PER_K + 1)[:-1], binades, [0.0]])
    return edges[:-1], edges[1:]


def _cell_errors(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y_lo, y_hi, bound of |tanh32 - tanh(-y/2)|) over the cells of one k."""
    y_lo, y_hi = _cells(k)
    n = y_lo.size
    col = (n, 1)
    y = _Q(y_lo.reshape(col), y_hi.reshape(col), np.zeros(col))  # y = -2a: exact
    t1 = _exact(k * LN2_HI, n)  # exact product
    r1 = _u(_add(y, t1, -1.0))
    lo_exact = _ln2_lo_exact()
    t2_val = k * lo_exact
    t2_err = abs(k) * (abs(LN2_LO - lo_exact) + 2.0 ** -52 * lo_exact) + U * abs(k * LN2_LO) \
        + (ETA if k else 0.0)  # k = 0: 0 * ln2_lo is exactly 0
    t2 = _Q(np.full(col, t2_val), np.full(col, t2_val), np.full(col, t2_err))
    r = _u(_add(r1, t2, -1.0))  # exact value: y - k ln2
    p = _exact(COEFFS[0], n)
    for c in COEFFS[1:]:
        p = _u(_add(_u(_mul(p, r)), _exact(c, n)))
    p = _u(_mul(p, r))  # computed T_8(r); exact interval: an enclosure of T_8 over r's
    big_r = np.maximum(np.abs(r.lo), np.abs(r.hi))
    trunc = np.exp(big_r) * big_r ** (DEGREE + 1) / math.factorial(DEGREE + 1)
    p = _Q(np.expm1(r.lo) - 1e-300, np.expm1(r.hi) + 1e-300, p.e + trunc)  # against expm1(r)
    scale, one, two = _exact(2.0 ** k, n), _exact(1.0, n), _exact(2.0, n)
    em = _u(_add(_u(_mul(scale, p)), _u(_add(scale, one, -1.0))))
    em = _Q(np.expm1(y_lo).reshape(col), np.expm1(y_hi).reshape(col), em.e)  # e^y - 1, exact
    den = _u(_add(two, em))
    q = _div(_Q(-em.hi, -em.lo, em.e), den)
    return y_lo, y_hi, q.e[:, 0]


@lru_cache(maxsize=1)
def tanh32_accuracy() -> tuple[float, float]:
    """(ABS, REL): ``|tanh32(z) - tanh(z)| <= ABS + REL |tanh(z)|`` for every float32 z."""
    abs_part, rel = 0.0, 0.0
    for k in range(0, -27, -1):
        y_lo, y_hi, err = _cell_errors(k)
        t_lo = np.tanh(-y_hi / 2.0)  # the smallest |tanh| of each cell (a = -y / 2)
        zero = -y_lo / 2.0 <= TINY  # near 0 the underflow terms count as absolute
        if np.any(zero):
            abs_part = max(abs_part, float(np.max(err[zero])))
        if np.any(~zero):
            rel = max(rel, float(np.max(err[~zero] / t_lo[~zero])))
        if k == -26 or np.min(y_lo) <= -2.0 * CLAMP:  # |z| > 9 returns tanh32(9)
            at_clamp = y_lo <= -2.0 * CLAMP
            if np.any(at_clamp):
                tail = float(np.max(err[at_clamp])) + (1.0 - math.tanh(CLAMP))
                rel = max(rel, tail / math.tanh(CLAMP))
    if not (math.isfinite(abs_part) and math.isfinite(rel)):
        raise ArithmeticError("the float32 tanh's error bound is not finite")
    return abs_part * SAFETY + 1e-45, rel * SAFETY
