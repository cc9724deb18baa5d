"""Interval arithmetic on ``(lo, hi)`` arrays: affine maps, products, sums, squares, with the
round-off of each step included.
"""

from __future__ import annotations

import numpy as np

from pinstt.intervals.roundoff import EPS, dot_gamma, pad


def magnitude(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``max |x|`` over ``[lo, hi]`` (exact: no rounding)."""
    return np.maximum(np.abs(lo), np.abs(hi))


def abs_range(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Range ``(near, far)`` of ``|x|`` over ``[lo, hi]`` (exact: no rounding)."""
    near = np.where((lo <= 0.0) & (hi >= 0.0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    return near, magnitude(lo, hi)


def affine_iv(lo: np.ndarray, hi: np.ndarray, w: np.ndarray,
              b: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Interval image of ``x @ w.T + b`` (centre-radius form, round-off included)."""
    mid = 0.5 * (lo + hi)
    rad = 0.5 * (hi - lo) + EPS * (np.abs(lo) + np.abs(hi))
    aw = np.abs(w).T
    zc = mid @ w.T
    zr = rad @ aw
    mag = (np.abs(mid) @ aw) + zr
    if b is not None:
        zc = zc + b
        mag = mag + np.abs(b)
    zr = zr + dot_gamma(w.shape[1]) * mag
    return zc - zr, zc + zr


def mul_iv(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray,
           bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval product (round-off included)."""
    p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
    lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
    hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return pad(lo, hi)


def scale_iv(s: np.ndarray | float, lo: np.ndarray, hi: np.ndarray,
             offset: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Interval image of ``offset + s * x`` for a constant ``s`` of either sign."""
    a, b = offset + s * lo, offset + s * hi
    return pad(np.minimum(a, b), np.maximum(a, b))


def add_iv(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray,
           bhi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval sum (round-off included)."""
    return pad(alo + blo, ahi + bhi)


def sq_iv(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval image of x^2."""
    near, far = abs_range(lo, hi)
    return pad(near * near, far * far)


def intersect(lo1: np.ndarray, hi1: np.ndarray, lo2: np.ndarray,
              hi2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Intersection of two sound enclosures of the same quantity."""
    return np.maximum(lo1, lo2), np.minimum(hi1, hi2)
