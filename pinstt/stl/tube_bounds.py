"""Predicate intervals over tube balls and the tube robustness.

For a tube with centres ``c`` (..., N, K*n) and radii ``r`` (..., N, K) (one ball per agent),
every predicate gets ``[lo, hi]`` containing ``h(x)`` for every ``x`` in the balls — exact for
balls, cylinders, half-spaces and linear predicates, sound (lo exact) for boxes — and the
formula's ``lo`` at t = 0 lower-bounds the robustness of every signal in the tube.
"""

from __future__ import annotations

import math
from typing import Any

from pinstt.errors import TrajectoryError
from pinstt.stl import ir
from pinstt.stl.backend import NUMPY
from pinstt.stl.semantics import (Bounds, IntervalAlgebra, check_length, evaluate, unit_halfspace,
                                  wrap_angle)


def _gap(ops: Any, x: Any) -> Any:
    """max(0, x), the distance from a ball to a point outside it; unclamped (a looser, still
    sound upper end) for the training backends, so that a tube ball overlapping a region's
    centre (two agents too close, an obstacle swallowed) still has a gradient pushing it out."""
    return x if getattr(ops, "unclamped_gap", False) else ops.relu(x)


def shape_bounds(ops: Any, shape: ir.Shape, c: Any, r: Any) -> Bounds:
    """Signed distance range of ``shape`` over balls ``B(c, r)``: c (..., n), r (...)."""
    if isinstance(shape, ir.Ball):
        d = ops.norm(c - ops.asarray(shape.center, c))
        return Bounds(shape.radius - d - r, shape.radius - _gap(ops, d - r))
    if isinstance(shape, ir.Cylinder):
        keep = [i for i in range(3) if i != shape.axis]
        d = ops.norm(c[..., keep] - ops.asarray(shape.center, c))
        return Bounds(shape.radius - d - r, shape.radius - _gap(ops, d - r))
    if isinstance(shape, ir.Box):
        off = ops.abs(c - ops.asarray(shape.center, c))
        half = ops.asarray(shape.half, c)
        lo = half - off - r[..., None]
        hi = half - ops.relu(off - r[..., None])
        if ops is NUMPY:
            return Bounds(lo.min(-1), hi.min(-1))
        return Bounds(lo.amin(dim=-1), hi.amin(dim=-1))
    if isinstance(shape, ir.HalfSpace):
        unit, offset = unit_halfspace(shape)
        mid = offset - (c * ops.asarray(unit, c)).sum(-1)
        return Bounds(mid - r, mid + r)
    if isinstance(shape, ir.Union_):
        parts = [shape_bounds(ops, s, c, r) for s in shape.parts]
        return Bounds(ops.reduce_max([b.lo for b in parts]), ops.reduce_max([b.hi for b in parts]))
    raise TypeError(f"not a shape: {shape!r}")


def _abs_wrap_range(ops: Any, lo: Any, hi: Any) -> tuple[Any, Any]:
    """Range of ``|wrap(e)|`` for e in [lo, hi] with -3pi/2 <= lo <= hi <= 3pi/2."""

    def aw(x: Any) -> Any:
        ax = ops.abs(x)
        return ops.minimum(ax, 2 * math.pi - ax)

    a, b = aw(lo), aw(hi)
    zero_in = (lo <= 0) & (hi >= 0)
    pi_in = ((lo <= math.pi) & (hi >= math.pi)) | ((lo <= -math.pi) & (hi >= -math.pi))
    mn = ops.minimum(a, b) * (1.0 - _as_float(ops, zero_in, a))
    mx_end = ops.maximum(a, b)
    mx = mx_end + (math.pi - mx_end) * _as_float(ops, pi_in, a)
    return mn, mx


def _as_float(ops: Any, mask: Any, like: Any) -> Any:
    return mask.astype(like.dtype) if ops is NUMPY else mask.to(like.dtype)


def predicate_bounds(ops: Any, p: ir.Predicate, layout: ir.SignalLayout, c: Any, r: Any) -> Bounds:
    """``[lo, hi]`` of h over the tube: c (..., N, dim), r (..., N, K) -> (..., N) each."""

    def agent(name: str | None) -> tuple[Any, Any]:
        i = 0 if name is None else layout.agents.index(name)
        return c[..., layout.agent_slice(name)], r[..., i]

    if isinstance(p, ir.InRegion):
        return shape_bounds(ops, p.region, *agent(p.agent))
    if isinstance(p, (ir.Relative, ir.Bearing)):
        ca, ra = agent(p.agent)
        cb, rb = agent(p.other)
        off, rad = ca - cb, ra + rb  # the offset ranges exactly over B(ca - cb, ra + rb)
        if isinstance(p, ir.Relative):
            return shape_bounds(ops, p.region, off, rad)
        mid, half = (p.lo + p.hi) / 2, (p.hi - p.lo) / 2
        d = ops.norm(off[..., :2])
        ratio = ops.minimum(rad / ops.maximum(d, 1e-300), 1.0)
        spread = _arcsin(ops, ratio)  # = pi/2 when the ball may contain the other agent
        e = wrap_angle(ops, ops.arctan2(off[..., 1], off[..., 0]) - mid)
        mn, mx = _abs_wrap_range(ops, e - spread, e + spread)
        near = _as_float(ops, d <= rad, d)
        mn = mn * (1.0 - near)
        mx = mx + (math.pi - mx) * near
        return Bounds(half - mx, half - mn)
    if isinstance(p, ir.Linear):
        mid = p.offset + 0.0 * c[..., 0]
        spread = 0.0 * mid
        per_agent: dict[int, float] = {}
        for idx, w in p.weights:
            mid = mid + w * c[..., idx]
            per_agent[idx // layout.agent_dim] = per_agent.get(idx // layout.agent_dim, 0.0) + w * w
        for i, w2 in per_agent.items():
            spread = spread + math.sqrt(w2) * r[..., i]
        return Bounds(mid - spread, mid + spread)
    raise TypeError(f"not a predicate: {p!r}")


def _arcsin(ops: Any, x: Any) -> Any:
    import numpy as np

    if ops is NUMPY:
        return np.arcsin(x)
    # torch is for training only: keep asin's gradient finite at 1 (the certificate uses numpy)
    return ops.torch.asin(ops.torch.clamp(x, max=1.0 - 1e-7))


def tube_robustness_signal(formula: ir.Formula, layout: ir.SignalLayout, c: Any, r: Any, dt: float,
                           ops: Any = NUMPY, closed_until: bool = True) -> Bounds:
    """Robustness bounds at every grid time of the tube ``(c, r)`` sampled with step ``dt``."""
    if r.shape[-1] != layout.n_agents:
        raise TrajectoryError(f"tube has {r.shape[-1]} radii per time but the spec has "
                              f"{layout.n_agents} agent(s)")
    like = Bounds(c[..., 0], c[..., 0])
    leaf_ops = getattr(ops, "leaf_ops", ops)  # smooth ops combine formulas, never predicates
    return evaluate(formula, lambda p: predicate_bounds(leaf_ops, p, layout, c, r),
                    IntervalAlgebra(ops, closed_until), dt, like)


def tube_robustness(spec: ir.Spec, c: Any, r: Any, dt: float, ops: Any = NUMPY,
                    closed_until: bool = True) -> Bounds:
    """Robustness bounds of ``spec`` at t = 0 over every signal of the tube."""
    check_length(spec.formula, c.shape[-2], dt)
    out = tube_robustness_signal(spec.formula, spec.layout, c, r, dt, ops, closed_until)
    return Bounds(out.lo[..., 0], out.hi[..., 0])
