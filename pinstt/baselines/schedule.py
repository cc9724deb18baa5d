"""Time-varying smooth robustness of the benchmarks' STL fragment, shared by CBF and PPC.

The fragment (Lindemann & Dimarogonas 2018): a conjunction of ``F[a,b] G[c,d] region``,
``F[a,b] region``, ``G[a,b] region`` and ``G[a,b] !region`` over box regions. Each reach task
gets a time t* (the order of the formula, the last at b - 1 s, the earlier ones a dwell plus
``TRAVEL`` s before the next), a requirement ``h_i(p) >= gamma_i(t)`` with gamma rising smoothly
from just below its value where the task starts (the start, or the previous target's centre)
when the previous dwell ends to ``margin`` by t*, held through the dwell, then dropped; avoid tasks keep ``-h_O(p) >= margin``. All pieces are combined by a log-sum-exp
smooth minimum (a lower bound of the true minimum, so b >= 0 implies every piece >= 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pinstt.errors import SpecError
from pinstt.stl import ir

TRAVEL = 5.0   # s between one dwell's end and the next t*
ETA = 40.0     # 1/m, sharpness of the smooth minimum
START_SLACK = 0.2  # m, gamma starts this far below h at the task's starting point


@dataclass(frozen=True)
class Piece:
    """One requirement ``sign * h_region(p) >= gamma(t)`` active on [t_on, t_off]."""

    box: ir.Box
    avoid: bool
    t_rise: float     # gamma starts rising
    t_star: float     # gamma reaches ``margin``
    t_off: float      # requirement dropped after this
    gamma0: float
    margin: float


def _box(f: ir.Formula) -> ir.Box:
    if isinstance(f, ir.InRegion) and isinstance(f.region, ir.Box):
        return f.region
    raise SpecError(f"outside the CBF/PPC fragment (box predicates only): {f!r}")


def pieces(spec: ir.Spec, x0: np.ndarray, workspace: tuple[float, float],
           margin: float = 0.05) -> list[Piece]:
    """The fragment's requirements for ``spec`` (refuses formulas outside it)."""
    args = spec.formula.args if isinstance(spec.formula, ir.And) else (spec.formula,)
    reach: list[tuple[ir.Box, float, float]] = []   # (box, deadline b, dwell d)
    out: list[Piece] = []
    for f in args:
        if isinstance(f, ir.Always) and isinstance(f.arg, ir.Not):
            out.append(Piece(_box(f.arg.arg), True, 0.0, 0.0, f.interval.b, 0.0, margin))
        elif isinstance(f, ir.Eventually) and isinstance(f.arg, ir.Always):
            reach.append((_box(f.arg.arg), f.interval.b, f.arg.interval.b - f.arg.interval.a))
        elif isinstance(f, ir.Eventually):
            reach.append((_box(f.arg), f.interval.b, 0.0))
        elif isinstance(f, ir.Always):
            box = _box(f.arg)
            out.append(Piece(box, False, 0.0, f.interval.a, f.interval.b,
                             _worst(box, workspace), margin))
        else:
            raise SpecError(f"outside the CBF/PPC fragment: {f!r}")
    t_next = None
    timed: list[Piece] = []
    for box, deadline, dwell in reversed(reach):
        t_star = deadline - 1.0 if t_next is None else min(deadline, t_next - dwell - TRAVEL)
        timed.append(Piece(box, False, 0.0, t_star, t_star + dwell, _worst(box, workspace), margin))
        t_next = t_star
    timed.reverse()
    for i, p in enumerate(timed):  # each rises after the previous dwell, from where it starts
        rise = timed[i - 1].t_off if i else 0.0
        start = np.asarray(timed[i - 1].box.center) if i else np.asarray(x0, dtype=float)
        g0 = float(box_h(p.box, start)) - START_SLACK
        timed[i] = Piece(p.box, False, rise, p.t_star, p.t_off, g0, margin)
    return timed + out


def _worst(box: ir.Box, workspace: tuple[float, float]) -> float:
    """Below h_box anywhere in the workspace (its value at the farthest corner, minus 0.1)."""
    lo, hi = workspace
    corners = np.array([[a, b] for a in (lo, hi) for b in (lo, hi)])
    return float(np.min(box_h(box, corners))) - 0.1


def box_faces(box: ir.Box, p: np.ndarray) -> np.ndarray:
    """(…, 4) the box's face margins ``half_i -+ (p_i - c_i)`` (their min is h_box)."""
    c, h = np.asarray(box.center), np.asarray(box.half)
    d = p - c
    return np.concatenate([h - d, h + d], axis=-1)


def box_h(box: ir.Box, p: np.ndarray) -> np.ndarray:
    """Signed distance-like robustness of ``p in box`` (pinstt's own)."""
    return np.min(box_faces(box, p), axis=-1)


def gamma(piece: Piece, t: float) -> float:
    """The requirement's level at time t (smoothstep rise from gamma0 to margin)."""
    if piece.avoid:
        return piece.margin
    if t >= piece.t_star:
        return piece.margin
    if t <= piece.t_rise:
        return piece.gamma0
    s = (t - piece.t_rise) / (piece.t_star - piece.t_rise)
    s = s * s * (3 - 2 * s)
    return piece.gamma0 + (piece.margin - piece.gamma0) * s


def active(piece: Piece, t: float) -> bool:
    """Whether the requirement is in force at t (a reach task from its rise to its dwell's end)."""
    return (piece.avoid or piece.t_rise <= t) and t <= piece.t_off


def soft_min(values: np.ndarray, eta: float = ETA) -> float:
    """Log-sum-exp lower bound of min(values)."""
    m = float(np.min(values))
    return m - float(np.log(np.sum(np.exp(-eta * (values - m))))) / eta


def barrier(ps: list[Piece], p: np.ndarray, t: float, eta: float = ETA,
            active_at: float | None = None) -> float:
    """b(p, t) = smooth min over active pieces of ``(sign h(p)) - gamma(t)`` (faces smoothed too).

    active_at: the time whose active set is used (default t), so that derivatives taken by
    differences never straddle a switch.
    """
    terms = []
    for piece in ps:
        if not active(piece, t if active_at is None else active_at):
            continue
        faces = box_faces(piece.box, p)
        g = gamma(piece, t)
        if piece.avoid:   # -h = max of the negated faces: LSE minus its overshoot bound
            neg = -faces
            m = float(np.max(neg))
            hmax = m + float(np.log(np.sum(np.exp(eta * (neg - m))))) / eta - np.log(4) / eta
            terms.append(np.array([hmax - g]))
        else:
            terms.append(faces - g)
    if not terms:
        return 1.0
    return soft_min(np.concatenate(terms), eta)


def derivatives(ps: list[Piece], p: np.ndarray, t: float, h: float = 1e-4) -> tuple[
        float, np.ndarray, np.ndarray, float, float, np.ndarray]:
    """b, grad_p b (2,), Hessian (2, 2), b_t, b_tt, d/dt grad_p b (2,) by central differences."""
    f = lambda q, s: barrier(ps, q, s, active_at=t)  # noqa: E731
    e = np.eye(2) * h
    b = f(p, t)
    grad = np.array([(f(p + e[i], t) - f(p - e[i], t)) / (2 * h) for i in range(2)])
    hess = np.empty((2, 2))
    for i in range(2):
        for j in range(2):
            hess[i, j] = (f(p + e[i] + e[j], t) - f(p + e[i] - e[j], t)
                          - f(p - e[i] + e[j], t) + f(p - e[i] - e[j], t)) / (4 * h * h)
    ht = 1e-3
    bt = (f(p, t + ht) - f(p, t - ht)) / (2 * ht)
    btt = (f(p, t + ht) - 2 * b + f(p, t - ht)) / (ht * ht)
    gpt = np.array([(f(p + e[i], t + ht) - f(p - e[i], t + ht) - f(p + e[i], t - ht)
                     + f(p - e[i], t - ht)) / (4 * h * ht) for i in range(2)])
    return b, grad, hess, bt, btt, gpt
