"""Quantitative STL semantics on a uniform time grid, one dispatch for every algebra.

Two algebras share :func:`evaluate`:

* :class:`PointAlgebra` — robustness of sampled signals (Donzé–Maler, standard until with
  the half-open window ``[t, t1)`` of rtamt's discrete-time monitor);
* :class:`IntervalAlgebra` — ``[lo, hi]`` bounds of the robustness of *every* signal in a tube
  (with ``closed_until=True`` the lower end of ``until`` uses the closed window
  ``[t, t1]``, which makes the grid evaluation sound for continuous time).

Both run on numpy or torch (:mod:`pinstt.stl.backend`); values have time on the last axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from pinstt.errors import TrajectoryError
from pinstt.stl import ir
from pinstt.stl.backend import INF, NUMPY

STEP_TOL = 1e-6


def to_steps(value: float, dt: float) -> int:
    """``value / dt`` as an integer number of samples, refusing a non-multiple."""
    k = value / dt
    n = round(k)
    if abs(k - n) > STEP_TOL * max(1.0, abs(k)):
        raise TrajectoryError(f"interval bound {value:g} s is not a multiple of the sampling "
                              f"period {dt:g} s; resample the signal or change the bound")
    return int(n)


def until_zero_lower(ops: Any, f: Any, g: Any, width: int) -> Any:
    """``out[m] = max_{j in [m, m+width]} min(g[j], min_{i in [m, j)} f[i])``.

    Doubling over the window: O(N log width) elementwise work, vectorised, differentiable.
    Blocks S_k = T_{2^k - 1} and Q_k = min of f over 2^k samples are combined bit by bit.
    """
    acc, prefix, covered = None, None, 0
    s_k, q_k, span = g, f, 1
    remaining = width + 1
    while remaining:
        if remaining & 1:
            block = ops.shift(s_k, covered, -INF)
            if acc is None:
                acc, prefix = block, ops.shift(q_k, covered, INF)
            else:
                acc = ops.maximum(acc, ops.minimum(prefix, block))
                prefix = ops.minimum(prefix, ops.shift(q_k, covered, INF))
            covered += span
        remaining >>= 1
        if remaining:
            s_k = ops.maximum(s_k, ops.minimum(q_k, ops.shift(s_k, span, -INF)))
            q_k = ops.minimum(q_k, ops.shift(q_k, span, INF))
            span *= 2
    return acc


def until_steps(ops: Any, f: Any, g: Any, a: int, b: int) -> Any:
    """Standard bounded until on samples: ``max_{j in [m+a, m+b]} min(g[j], min_{[m, j)} f)``."""
    tail = ops.shift(until_zero_lower(ops, f, g, b - a), a, -INF)
    if a == 0:
        return tail
    return ops.minimum(ops.window_min(f, 0, a - 1), tail)


class PointAlgebra:
    """Robustness values of sampled signals: one array per sub-formula."""

    def __init__(self, ops: Any = NUMPY) -> None:
        self.ops = ops

    def const(self, like: Any, value: float) -> Any:
        return self.ops.full_like(like, value)

    def neg(self, v: Any) -> Any:
        return -v

    def min(self, vs: list[Any]) -> Any:
        return self.ops.reduce_min(vs)

    def max(self, vs: list[Any]) -> Any:
        return self.ops.reduce_max(vs)

    def window_max(self, v: Any, a: int, b: int) -> Any:
        return self.ops.window_max(v, a, b)

    def window_min(self, v: Any, a: int, b: int) -> Any:
        return self.ops.window_min(v, a, b)

    def until(self, f: Any, g: Any, a: int, b: int) -> Any:
        return until_steps(self.ops, f, g, a, b)


@dataclass
class Bounds:
    """Lower and upper robustness bounds, arrays of the same shape."""

    lo: Any
    hi: Any


class IntervalAlgebra:
    """Robustness intervals over every signal of a tube."""

    def __init__(self, ops: Any = NUMPY, closed_until: bool = True) -> None:
        self.ops, self.closed_until = ops, closed_until

    def const(self, like: Bounds, value: float) -> Bounds:
        return Bounds(self.ops.full_like(like.lo, value), self.ops.full_like(like.lo, value))

    def neg(self, v: Bounds) -> Bounds:
        return Bounds(-v.hi, -v.lo)

    def min(self, vs: list[Bounds]) -> Bounds:
        return Bounds(self.ops.reduce_min([v.lo for v in vs]), self.ops.reduce_min([v.hi for v in vs]))

    def max(self, vs: list[Bounds]) -> Bounds:
        return Bounds(self.ops.reduce_max([v.lo for v in vs]), self.ops.reduce_max([v.hi for v in vs]))

    def window_max(self, v: Bounds, a: int, b: int) -> Bounds:
        return Bounds(self.ops.window_max(v.lo, a, b), self.ops.window_max(v.hi, a, b))

    def window_min(self, v: Bounds, a: int, b: int) -> Bounds:
        return Bounds(self.ops.window_min(v.lo, a, b), self.ops.window_min(v.hi, a, b))

    def until(self, f: Bounds, g: Bounds, a: int, b: int) -> Bounds:
        # closed window [t, t1] for f: min over [m, j] = min(min over [m, j), f[j])
        g_lo = self.ops.minimum(f.lo, g.lo) if self.closed_until else g.lo
        return Bounds(until_steps(self.ops, f.lo, g_lo, a, b), until_steps(self.ops, f.hi, g.hi, a, b))


Leaf = Callable[[ir.Formula], Any]


def evaluate(f: ir.Formula, leaf: Leaf, alg: Any, dt: float, like: Any) -> Any:
    """Evaluate ``f`` on the grid: ``leaf(pred)`` gives predicate values, ``alg`` combines.

    ``like`` is any value of the algebra (its shape/dtype is used for constants).
    """

    def ev(g: ir.Formula) -> Any:
        if isinstance(g, ir.TrueF):
            return alg.const(like, INF)
        if isinstance(g, ir.FalseF):
            return alg.const(like, -INF)
        if isinstance(g, ir.PREDICATES):
            return leaf(g)
        if isinstance(g, ir.Not):
            return alg.neg(ev(g.arg))
        if isinstance(g, ir.And):
            return alg.min([ev(a) for a in g.args])
        if isinstance(g, ir.Or):
            return alg.max([ev(a) for a in g.args])
        if isinstance(g, ir.Implies):
            return alg.max([alg.neg(ev(g.lhs)), ev(g.rhs)])
        if isinstance(g, ir.Iff):
            lhs, rhs = ev(g.lhs), ev(g.rhs)
            return alg.min([alg.max([alg.neg(lhs), rhs]), alg.max([lhs, alg.neg(rhs)])])
        a, b = to_steps(g.interval.a, dt), to_steps(g.interval.b, dt)
        if isinstance(g, ir.Eventually):
            return alg.window_max(ev(g.arg), a, b)
        if isinstance(g, ir.Always):
            return alg.window_min(ev(g.arg), a, b)
        if isinstance(g, ir.Until):
            return alg.until(ev(g.lhs), ev(g.rhs), a, b)
        raise TypeError(f"not a formula: {g!r}")

    return ev(f)


# ----------------------------------------------------------------------------------------
# Point predicates


def shape_distance(ops: Any, shape: ir.Shape, p: Any) -> Any:
    """Signed distance of points ``p`` (..., n) to ``shape`` (positive inside), (...,)."""
    if isinstance(shape, ir.Ball):
        return shape.radius - ops.norm(p - ops.asarray(shape.center, p))
    if isinstance(shape, ir.Box):
        d = ops.asarray(shape.half, p) - ops.abs(p - ops.asarray(shape.center, p))
        return d.min(-1) if ops is NUMPY else d.amin(dim=-1)
    if isinstance(shape, ir.Cylinder):
        keep = [i for i in range(3) if i != shape.axis]
        return shape.radius - ops.norm(p[..., keep] - ops.asarray(shape.center, p))
    if isinstance(shape, ir.HalfSpace):
        unit, offset = unit_halfspace(shape)
        return offset - (p * ops.asarray(unit, p)).sum(-1)
    if isinstance(shape, ir.Union_):
        return ops.reduce_max([shape_distance(ops, s, p) for s in shape.parts])
    raise TypeError(f"not a shape: {shape!r}")


def unit_halfspace(shape: ir.HalfSpace) -> tuple[tuple[float, ...], float]:
    """The half-space as (unit normal, offset), so its function is a signed distance; scaling
    first (hypot never underflows) keeps tiny or huge normals exact."""
    norm = math.hypot(*shape.normal)
    return tuple(v / norm for v in shape.normal), shape.offset / norm


def wrap_angle(ops: Any, x: Any) -> Any:
    """Angle wrapped into (-pi, pi]."""
    return ops.arctan2(_sin(ops, x), _cos(ops, x))


def _sin(ops: Any, x: Any) -> Any:
    return np.sin(x) if ops is NUMPY else ops.torch.sin(x)


def _cos(ops: Any, x: Any) -> Any:
    return np.cos(x) if ops is NUMPY else ops.torch.cos(x)


def predicate_values(ops: Any, p: ir.Predicate, layout: ir.SignalLayout, x: Any) -> Any:
    """h(x) for a signal ``x`` (..., N, dim) -> (..., N)."""
    if isinstance(p, ir.InRegion):
        return shape_distance(ops, p.region, x[..., layout.agent_slice(p.agent)])
    if isinstance(p, ir.Relative):
        off = x[..., layout.agent_slice(p.agent)] - x[..., layout.agent_slice(p.other)]
        return shape_distance(ops, p.region, off)
    if isinstance(p, ir.Bearing):
        off = x[..., layout.agent_slice(p.agent)] - x[..., layout.agent_slice(p.other)]
        angle = ops.arctan2(off[..., 1], off[..., 0])
        mid, half = (p.lo + p.hi) / 2, (p.hi - p.lo) / 2
        return half - ops.abs(wrap_angle(ops, angle - mid))
    if isinstance(p, ir.Linear):
        out = p.offset + 0.0 * x[..., 0]
        for idx, w in p.weights:
            out = out + w * x[..., idx]
        return out
    raise TypeError(f"not a predicate: {p!r}")


def robustness_signal(formula: ir.Formula, layout: ir.SignalLayout, x: Any, dt: float,
                      ops: Any = NUMPY) -> Any:
    """Robustness at every sample: ``x`` (..., N, dim) -> (..., N).

    Values at samples k with ``k*dt + horizon(formula) > (N-1)*dt`` see a truncated signal;
    use :func:`robustness` for the checked value at t = 0.
    """
    like = x[..., 0]
    leaf_ops = getattr(ops, "leaf_ops", ops)  # smooth ops combine formulas, never predicates
    return evaluate(formula, lambda p: predicate_values(leaf_ops, p, layout, x), PointAlgebra(ops),
                    dt, like)


def check_length(formula: ir.Formula, n_samples: int, dt: float) -> None:
    """Refuse a signal shorter than the formula's horizon."""
    need = ir.formula_horizon(formula)
    have = (n_samples - 1) * dt
    # the rounding tolerance stays below half a step: one sample short is always refused
    if have + min(STEP_TOL * max(1.0, need), 0.5 * dt) < need:
        raise TrajectoryError(f"signal covers {have:.9g} s but the formula needs {need:.9g} s "
                              f"({to_steps(need, dt) + 1} samples at dt = {dt:g} s, got {n_samples})")


def robustness(spec: ir.Spec, x: Any, dt: float, ops: Any = NUMPY) -> Any:
    """Robustness of ``spec`` at t = 0 for signal(s) ``x`` (..., N, dim) -> (...)."""
    if x.shape[-1] != spec.layout.dim:
        raise TrajectoryError(f"signal has {x.shape[-1]} components but the spec declares "
                              f"{spec.layout.dim} ({', '.join(spec.layout.names())})")
    check_length(spec.formula, x.shape[-2], dt)
    return robustness_signal(spec.formula, spec.layout, x, dt, ops)[..., 0]
