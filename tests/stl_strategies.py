"""Hypothesis strategies for the STL IR: layouts, regions, predicates, formulas, whole specs."""

from __future__ import annotations

import math

from hypothesis import assume, strategies as st

from pinstt.stl import ir
from pinstt.stl.parser import MAX_HORIZON
from pinstt.stl.printer import format_shape

#: any finite float (the printer must round-trip all of them)
finite = st.floats(allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=0.0, exclude_min=True, allow_infinity=False)
nonzero = finite.filter(lambda v: v != 0.0)
#: interval bounds: non-negative, small enough that sums of nested bounds stay finite
bound = st.floats(min_value=0.0, max_value=1e6, allow_nan=False)


@st.composite
def layouts(draw: st.DrawFn) -> ir.SignalLayout:
    """A single-agent layout of 1-3 components or 2-3 agents of 2-3 components."""
    n = draw(st.integers(1, 3))
    comps = ("x", "y", "z")[:n] if draw(st.booleans()) else ("p", "q", "w")[:n]
    if n >= 2 and draw(st.booleans()):
        k = draw(st.integers(2, 3))
        return ir.SignalLayout(comps, tuple(f"a{i + 1}" for i in range(k)))
    return ir.SignalLayout(comps)


def vectors(dim: int, elems: st.SearchStrategy = finite) -> st.SearchStrategy:
    """Tuples of ``dim`` floats."""
    return st.tuples(*[elems] * dim)


def primitive_shapes(dim: int) -> st.SearchStrategy:
    """Ball, box, half-space (and cylinder in 3-D) of dimension ``dim``."""
    options = [
        st.builds(ir.Ball, vectors(dim), positive),
        st.builds(ir.Box, vectors(dim), vectors(dim, positive)),
        st.builds(ir.HalfSpace, vectors(dim).filter(any), finite),
    ]
    if dim == 3:
        options.append(st.builds(ir.Cylinder, st.integers(0, 2), vectors(2), positive))
    return st.one_of(options)


def shapes(dim: int) -> st.SearchStrategy:
    """A primitive shape or a flat union of 2-3 of them."""
    prims = primitive_shapes(dim)
    return st.one_of(prims, st.lists(prims, min_size=2, max_size=3).map(lambda p: ir.Union_(tuple(p))))


def intervals(bounds: st.SearchStrategy = bound) -> st.SearchStrategy:
    """``Interval(a, b)`` with ``0 <= a <= b``."""
    return st.tuples(bounds, bounds).map(lambda ab: ir.Interval(min(ab), max(ab)))


@st.composite
def linear_predicates(draw: st.DrawFn, layout: ir.SignalLayout,
                      coeffs: st.SearchStrategy = nonzero, offsets: st.SearchStrategy = finite) -> ir.Linear:
    """``sum w_i x_i + c >= 0`` with distinct sorted indices and non-zero weights."""
    idx = draw(st.lists(st.integers(0, layout.dim - 1), min_size=1, max_size=3, unique=True))
    return ir.Linear(tuple((i, draw(coeffs)) for i in sorted(idx)), draw(offsets))


@st.composite
def predicates(draw: st.DrawFn, layout: ir.SignalLayout, regions: dict[str, ir.Shape]) -> ir.Formula:
    """Any predicate that the parser can produce for this layout and these regions."""
    dim = layout.agent_dim
    options = ["linear"]
    if regions:
        options.append("region")
    if layout.agents:
        options += ["inline", "relative", "distance", "bearing"]
    kind = draw(st.sampled_from(options))
    if kind == "linear":
        return draw(linear_predicates(layout))
    agent = draw(st.sampled_from(layout.agents)) if layout.agents else None
    if kind == "region":
        name = draw(st.sampled_from(sorted(regions)))
        return ir.InRegion(name, regions[name], agent)
    if kind == "inline":
        shape = draw(primitive_shapes(dim))
        return ir.InRegion(format_shape(shape, layout), shape, agent)
    other = draw(st.sampled_from([a for a in layout.agents if a != agent]))
    if kind == "relative":
        region = draw(st.one_of(primitive_shapes(dim), *(
            [st.sampled_from(sorted(regions.values(), key=repr))] if regions else [])))
        return ir.Relative(agent, other, region)
    if kind == "distance":
        near = ir.Relative(agent, other, ir.Ball((0.0,) * dim, draw(positive)))
        return near if draw(st.booleans()) else ir.Not(near)
    lo = draw(st.floats(-10, 10))
    width = draw(st.floats(1e-3, 2 * math.pi - 1e-3))
    return ir.Bearing(agent, other, lo, lo + width)


def formulas(leaves: st.SearchStrategy, bounds: st.SearchStrategy = bound,
             max_leaves: int = 12, ops: tuple[str, ...] = ("not", "and", "or", "implies", "iff",
                                                           "F", "G", "U")) -> st.SearchStrategy:
    """Random formulas over ``leaves`` with the operators ``ops``."""

    def extend(children: st.SearchStrategy) -> st.SearchStrategy:
        pair = st.tuples(children, children)
        table = {
            "not": children.map(ir.Not),
            "and": st.lists(children, min_size=2, max_size=3).map(lambda a: ir.And(tuple(a))),
            "or": st.lists(children, min_size=2, max_size=3).map(lambda a: ir.Or(tuple(a))),
            "implies": pair.map(lambda p: ir.Implies(*p)),
            "iff": pair.map(lambda p: ir.Iff(*p)),
            "F": st.builds(ir.Eventually, intervals(bounds), children),
            "G": st.builds(ir.Always, intervals(bounds), children),
            "U": st.builds(lambda i, p: ir.Until(i, *p), intervals(bounds), pair),
        }
        return st.one_of([table[o] for o in ops])

    return st.recursive(leaves, extend, max_leaves=max_leaves)


@st.composite
def specs(draw: st.DrawFn) -> ir.Spec:
    """A whole random spec (layout, 0-3 regions, a formula, a horizon it fits in)."""
    layout = draw(layouts())
    n_regions = draw(st.integers(0, 3))
    regions = {f"Reg{i}": draw(shapes(layout.agent_dim)) for i in range(n_regions)}
    leaves = st.one_of(st.just(ir.TrueF()), st.just(ir.FalseF()), predicates(layout, regions))
    formula = draw(formulas(leaves))
    need = ir.formula_horizon(formula)
    assume(need + 10.0 <= MAX_HORIZON)  # the parser refuses horizons past its cap
    horizon = need + draw(st.floats(0.0, 10.0)) if need > 0 else draw(positive.filter(lambda h: h < MAX_HORIZON / 10))
    return ir.Spec(layout, horizon, tuple(regions.items()), formula)
