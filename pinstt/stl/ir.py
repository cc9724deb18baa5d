"""The STL intermediate representation: frozen dataclasses for layouts, regions, formulas.

Temporal operators stay nodes (never unrolled). Source positions are carried for error
messages but excluded from equality, so ``parse(print(ir)) == ir``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Union

# ----------------------------------------------------------------------------------------
# Signal layout


@dataclass(frozen=True)
class SignalLayout:
    """Components of the signal; for multi-agent tasks every agent has the same components.

    The flat signal vector is agent-major: agent i, component j sits at ``i * n + j``.
    """

    components: tuple[str, ...]
    agents: tuple[str, ...] = ()

    @property
    def agent_dim(self) -> int:
        """Components per agent (n)."""
        return len(self.components)

    @property
    def n_agents(self) -> int:
        """Number of agents (1 for a single-agent signal)."""
        return max(1, len(self.agents))

    @property
    def dim(self) -> int:
        """Length of the flat signal vector."""
        return self.agent_dim * self.n_agents

    def agent_slice(self, agent: str | None) -> slice:
        """Indices of ``agent``'s components in the flat vector (None: the only agent)."""
        i = 0 if agent is None else self.agents.index(agent)
        return slice(i * self.agent_dim, (i + 1) * self.agent_dim)

    def names(self) -> tuple[str, ...]:
        """Flat component names (``a1.x`` for agents)."""
        if not self.agents:
            return self.components
        return tuple(f"{a}.{c}" for a in self.agents for c in self.components)


# ----------------------------------------------------------------------------------------
# Regions (subsets of one agent's space)


@dataclass(frozen=True)
class Ball:
    """``{p : ||p - center||_2 <= radius}``; signed distance ``radius - ||p - center||``."""

    center: tuple[float, ...]
    radius: float

    @property
    def dim(self) -> int:
        return len(self.center)


@dataclass(frozen=True)
class Box:
    """``{p : |p_i - center_i| <= half_i}``; signed distance ``min_i (half_i - |p_i - c_i|)``."""

    center: tuple[float, ...]
    half: tuple[float, ...]

    @property
    def dim(self) -> int:
        return len(self.center)


@dataclass(frozen=True)
class Cylinder:
    """Infinite cylinder along component ``axis`` (index), a disc in the other two components."""

    axis: int
    center: tuple[float, float]
    radius: float

    @property
    def dim(self) -> int:
        return 3


@dataclass(frozen=True)
class HalfSpace:
    """``{p : normal . p <= offset}``; signed distance ``(offset - normal . p) / ||normal||``."""

    normal: tuple[float, ...]
    offset: float

    @property
    def dim(self) -> int:
        return len(self.normal)


@dataclass(frozen=True)
class Union_:
    """Union of regions; signed distance is the max of the parts'."""

    parts: tuple["Shape", ...]

    @property
    def dim(self) -> int:
        return self.parts[0].dim


Shape = Union[Ball, Box, Cylinder, HalfSpace, Union_]


def shapes_of(region: Shape) -> tuple[Shape, ...]:
    """The primitive shapes of a region (a union flattened)."""
    if isinstance(region, Union_):
        return tuple(s for part in region.parts for s in shapes_of(part))
    return (region,)


# ----------------------------------------------------------------------------------------
# Formulas


@dataclass(frozen=True)
class Interval:
    """A closed time interval ``[a, b]`` with ``0 <= a <= b`` (seconds)."""

    a: float
    b: float


@dataclass(frozen=True)
class Pos:
    """Where a node came from in its source file (1-based)."""

    line: int
    column: int


def _pos() -> Pos | None:
    return field(default=None, compare=False, repr=False)  # type: ignore[return-value]


@dataclass(frozen=True)
class TrueF:
    """The constant ``true`` (robustness +inf)."""

    pos: Pos | None = _pos()


@dataclass(frozen=True)
class FalseF:
    """The constant ``false`` (robustness -inf)."""

    pos: Pos | None = _pos()


@dataclass(frozen=True)
class InRegion:
    """``agent`` (or the only agent, None) is in the named region; h = signed distance."""

    name: str
    region: Shape
    agent: str | None = None
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Relative:
    """The offset ``p_agent - p_other`` lies in ``region`` (distances, formation offsets)."""

    agent: str
    other: str
    region: Shape
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Bearing:
    """The angle of ``p_agent - p_other`` (first two components) lies in ``[lo, hi]`` (rad).

    h = half-width - |wrap(angle - mid)|, in radians.
    """

    agent: str
    other: str
    lo: float
    hi: float
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Linear:
    """``sum_i weights[i] * x[index_i] + offset >= 0`` over the flat signal (h = that sum)."""

    weights: tuple[tuple[int, float], ...]
    offset: float
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Not:
    arg: "Formula"
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class And:
    """n-ary conjunction (robustness min)."""

    args: tuple["Formula", ...]
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Or:
    """n-ary disjunction (robustness max)."""

    args: tuple["Formula", ...]
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Implies:
    lhs: "Formula"
    rhs: "Formula"
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Iff:
    lhs: "Formula"
    rhs: "Formula"
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Eventually:
    interval: Interval
    arg: "Formula"
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Always:
    interval: Interval
    arg: "Formula"
    pos: Pos | None = _pos()


@dataclass(frozen=True)
class Until:
    """Standard until: ``lhs`` holds on ``[t, t1)`` until ``rhs`` at some ``t1 in [t+a, t+b]``."""

    interval: Interval
    lhs: "Formula"
    rhs: "Formula"
    pos: Pos | None = _pos()


Predicate = Union[InRegion, Relative, Bearing, Linear]
Formula = Union[TrueF, FalseF, InRegion, Relative, Bearing, Linear, Not, And, Or, Implies, Iff,
                Eventually, Always, Until]
PREDICATES = (InRegion, Relative, Bearing, Linear)
TEMPORAL = (Eventually, Always, Until)


@dataclass(frozen=True)
class Spec:
    """A whole task: signal layout, horizon t_f, named regions and the formula."""

    layout: SignalLayout
    horizon: float
    regions: tuple[tuple[str, Shape], ...]
    formula: Formula
    source: str | None = field(default=None, compare=False, repr=False)

    def region(self, name: str) -> Shape:
        """The region declared as ``name``."""
        return dict(self.regions)[name]


# ----------------------------------------------------------------------------------------
# Helpers the later stages need


def children(f: Formula) -> tuple[Formula, ...]:
    """Direct sub-formulas of ``f``."""
    if isinstance(f, (Not, Eventually, Always)):
        return (f.arg,)
    if isinstance(f, (And, Or)):
        return f.args
    if isinstance(f, (Implies, Iff, Until)):
        return (f.lhs, f.rhs)
    return ()


def formula_horizon(f: Formula) -> float:
    """Length of signal (seconds from t=0) that ``f`` at time 0 depends on."""
    below = max((formula_horizon(c) for c in children(f)), default=0.0)
    if isinstance(f, TEMPORAL):
        return f.interval.b + below
    return below


def interval_bounds(f: Formula) -> set[float]:
    """Every interval bound a, b in ``f`` (the time grid spacing must divide all of them)."""
    out: set[float] = set()
    if isinstance(f, TEMPORAL):
        out |= {f.interval.a, f.interval.b}
    for c in children(f):
        out |= interval_bounds(c)
    return out


def predicates(f: Formula) -> list[Predicate]:
    """All predicate leaves of ``f``, in order of appearance."""
    if isinstance(f, PREDICATES):
        return [f]
    return [p for c in children(f) for p in predicates(c)]


def predicate_lipschitz(p: Predicate, layout: SignalLayout | None = None) -> float:
    """Lipschitz constant of the predicate function h w.r.t. the flat signal (2-norm).

    Bearing predicates are not globally Lipschitz (1/distance); this returns ``inf`` for them
    and the interval semantics bounds them directly.
    """
    if isinstance(p, InRegion):
        return 1.0
    if isinstance(p, Relative):
        return math.sqrt(2.0)  # h(p_a - p_b): 1-Lipschitz in the offset, |d offset| <= sqrt2 |d x|
    if isinstance(p, Linear):
        return math.sqrt(sum(w * w for _, w in p.weights))
    return math.inf
