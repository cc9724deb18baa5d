"""Affine arithmetic with rounding padded (docs/architecture.md): the joint-space algebra the arm
proofs enclose their dynamics with (noise symbols: joint offsets from a cell's centre, payload)."""

from __future__ import annotations

from typing import Any

import numpy as np

from pinstt.intervals.roundoff import TINY as _TINY
from pinstt.intervals.roundoff import U64 as _U  # unit round-off of float64


class Aff:
    """Affine form ``c + sum_k g_k eps_k + [-e, e]`` over noise symbols eps_k in [-1, 1]
    (symbols 0..6: the joint angles' offsets from the cell centre, 7: the payload mass), with
    arrays ``c (...)``, ``g (..., K)`` and ``e (...) >= 0``. Linear operations keep the
    correlations (no wrapping of rotations); a product puts its quadratic part into ``e``. Every
    operation adds the floating-point rounding of what it computed to ``e``."""

    __slots__ = ("c", "g", "e")

    def __init__(self, c: Any, g: Any = None, e: Any = None) -> None:
        self.c = np.asarray(c, dtype=float)
        self.g = np.zeros(self.c.shape + (K_SYMBOLS,)) if g is None else np.asarray(g, float)
        self.e = np.zeros(self.c.shape) if e is None else np.asarray(e, dtype=float)

    @property
    def rad(self) -> np.ndarray:
        """Upper bound of |x - c| (rounded up)."""
        return (np.abs(self.g).sum(axis=-1) + self.e) * (1 + (K_SYMBOLS + 2) * _U) + _TINY

    @property
    def mag(self) -> np.ndarray:
        """Upper bound of |x|."""
        return (np.abs(self.c) + self.rad) * (1 + 2 * _U) + _TINY

    def interval(self) -> tuple[np.ndarray, np.ndarray]:
        """(mid, rad) of the range."""
        return self.c.copy(), self.rad

    def __getitem__(self, key: Any) -> Aff:
        k = key if isinstance(key, tuple) else (key,)
        return Aff(self.c[key], self.g[k + (slice(None),)], self.e[key])

    def __add__(self, o: Any) -> Aff:
        if not isinstance(o, Aff):
            o = np.asarray(o, dtype=float)
            c = self.c + o
            e = self.e * (1 + 2 * _U) + _U * (np.abs(self.c) + np.abs(o)) + _TINY
            return Aff(c, np.broadcast_to(self.g, c.shape + (K_SYMBOLS,)), e)
        c, g = self.c + o.c, self.g + o.g
        e = self.e + o.e
        e = e * (1 + 2 * _U) + 2 * _U * (self.mag + o.mag) + _TINY
        return Aff(c, g, e)

    __radd__ = __add__

    def __neg__(self) -> Aff:
        return Aff(-self.c, -self.g, self.e)

    def __sub__(self, o: Any) -> Aff:
        return self + (-o)

    def __rsub__(self, o: Any) -> Aff:
        return (-self) + o

    def __mul__(self, o: Any) -> Aff:
        if not isinstance(o, Aff):      # an exact constant
            o = np.asarray(o, dtype=float)
            c = self.c * o
            g = self.g * o[..., None]
            ao = np.abs(o)
            e = self.e * ao * (1 + 3 * _U) + 3 * _U * self.mag * ao + _TINY
            return Aff(c, g, e)
        c = self.c * o.c
        g = self.c[..., None] * o.g + o.c[..., None] * self.g
        ra = np.abs(self.g).sum(axis=-1) + self.e
        rb = np.abs(o.g).sum(axis=-1) + o.e
        e = np.abs(self.c) * o.e + np.abs(o.c) * self.e + ra * rb
        e = e * (1 + 6 * _U) + 6 * _U * self.mag * o.mag + _TINY
        return Aff(c, g, e)

    __rmul__ = __mul__

    def sum(self, axis: int = -1) -> Aff:
        """Sum along ``axis`` (of c's dimensions; negative counts from c's last)."""
        ax = axis if axis >= 0 else self.c.ndim + axis
        n = self.c.shape[ax]
        c = self.c.sum(axis=ax)
        g = self.g.sum(axis=ax)
        e = self.e.sum(axis=ax)
        e = e * (1 + (n + 1) * _U) + (n + 1) * _U * self.mag.sum(axis=ax) + _TINY
        return Aff(c, g, e)


K_SYMBOLS = 8


def symbol_range(lo: float, hi: float, symbol: int) -> Aff:
    """Every x in [lo, hi] as the affine form mid + half eps_symbol (its rounding padded)."""
    g = np.zeros(K_SYMBOLS)
    g[symbol] = 0.5 * (hi - lo)
    return Aff(np.asarray(0.5 * (lo + hi)), g, np.asarray(4 * _U * max(abs(lo), abs(hi)) + _TINY))


def stack(items: list[Aff], axis: int = -1) -> Aff:
    """Stack affine forms along a new axis of c (negative counts from c's end)."""
    shape = np.broadcast_shapes(*[i.c.shape for i in items])
    ax = axis if axis >= 0 else len(shape) + 1 + axis
    return Aff(np.stack([np.broadcast_to(i.c, shape) for i in items], axis=ax),
               np.stack([np.broadcast_to(i.g, shape + (K_SYMBOLS,)) for i in items], axis=ax),
               np.stack([np.broadcast_to(i.e, shape) for i in items], axis=ax))


def _pad(m: np.ndarray, r: np.ndarray, k: int) -> np.ndarray:
    """Radius r widened for k roundings of the midpoint and of the radius itself."""
    return r * (1 + k * _U) + k * _U * np.abs(m) + _TINY


def cross(a: Any, b: Any) -> Aff:
    """Cross product of 3-vectors (last axis of c); either may be a constant array."""
    i, j = [1, 2, 0], [2, 0, 1]
    ai, aj = (a[..., i], a[..., j])
    bi, bj = (b[..., i], b[..., j])
    return ai * bj - aj * bi if isinstance(ai, Aff) else -(bi * aj) + bj * ai


def matvec(a: Any, v: Aff) -> Aff:
    """``a @ v`` for matrices a (..., n, n) (affine or constant) and affine vectors v (..., n)."""
    return (v[..., None, :] * a).sum(axis=-1)


def const_matvec(mat: np.ndarray, v: Aff) -> Aff:
    """``mat @ v`` for an exact constant (3, 3) matrix and affine vectors v (..., 3)."""
    am = np.abs(mat)
    c = v.c @ mat.T
    g = np.einsum("ij,...jk->...ik", mat, v.g)
    e = v.e @ am.T
    e = e * (1 + 4 * _U) + 5 * _U * (v.mag @ am.T) + _TINY
    return Aff(c, g, e)


def sin_cos(lo: np.ndarray, hi: np.ndarray, symbol: int) -> tuple[Aff, Aff]:
    """sin q and cos q for q in [lo, hi] (N,) as affine forms in noise symbol ``symbol``:
    q = m + h eps, sin q = sin m + h cos m eps + R with
    |R| <= |sin m| (1 - cos h) + |cos m| (h - sin h) (and cos likewise)."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    m = 0.5 * (lo + hi)
    h = np.maximum(hi - m, m - lo) * (1 + 2 * _U)
    if np.any(h > np.pi):  # 1 - cos(h eps) <= 1 - cos h needs h <= pi
        raise ValueError("sin_cos: a cell's half-width exceeds pi; split the joint box finer")
    sm, cm = np.sin(m), np.cos(m)
    one_minus_cos = 2.0 * np.sin(0.5 * h) ** 2 * (1 + 8 * _U) + _TINY
    h_minus_sin = h ** 3 / 6.0 * (1 + 8 * _U) + _TINY
    lib = 4 * _U   # libm's error on sin, cos (< 1 ulp), generously
    gs = np.zeros(m.shape + (K_SYMBOLS,))
    gc = np.zeros(m.shape + (K_SYMBOLS,))
    gs[..., symbol] = h * cm
    gc[..., symbol] = -h * sm
    es = (np.abs(sm) * one_minus_cos + np.abs(cm) * h_minus_sin) * (1 + 4 * _U) \
        + lib * (1 + h) + _TINY
    ec = (np.abs(cm) * one_minus_cos + np.abs(sm) * h_minus_sin) * (1 + 4 * _U) \
        + lib * (1 + h) + _TINY
    return Aff(sm, gs, es), Aff(cm, gc, ec)
