"""Round-off allowances: how far a float64 (or float32) computation may be from the exact value.

Every enclosure of :mod:`pinstt.intervals` is widened outward by these, so a bound computed in
floating point still contains the exact range (docs/architecture.md, "The trust boundary").
"""

from __future__ import annotations

import numpy as np


#: float64 machine epsilon (the spacing of float64 numbers at 1)
EPS = float(np.finfo(np.float64).eps)
#: unit round-off of float64 and of float32 (half their epsilon)
U64, U32 = 2.0 ** -53, 2.0 ** -24
#: added to a radius so that it covers underflow (below float64's smallest normal numbers)
TINY = 1e-300
#: Elementwise round-off allowance (absolute, scaled by 1 + |value|) after a nonlinear op.
PAD = 16.0 * EPS
#: Outward allowance for tabulated critical values (:mod:`pinstt.intervals.activations`; they
#: are exact to ~1e-16).
CRIT_PAD = 1e-12


def pad(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Widen an interval by the elementwise round-off allowance."""
    return lo - PAD * (1.0 + np.abs(lo)), hi + PAD * (1.0 + np.abs(hi))


def gamma(n: int, u: float) -> float:
    """Higham's ``gamma_n = n u / (1 - n u)``: the relative error of ``n`` roundings of unit
    round-off ``u``, in any order (a dot product of ``n`` terms, with or without FMA)."""
    return n * u / (1.0 - n * u)


def dot_gamma(n: int) -> float:
    """Dot-product round-off factor of the float64 proofs for ``n`` terms: ``gamma_{n+2}`` of
    the machine epsilon, with a safety factor of 2."""
    return 2.0 * gamma(n + 2, EPS)
