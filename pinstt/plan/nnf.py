"""Negation normal form of a formula for the planner: negations only on predicates."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

from pinstt.errors import SpecError
from pinstt.stl import ir


@dataclass(frozen=True)
class Atom:
    """A predicate, required with robustness >= rho (positive) or <= -rho (negated)."""

    pred: ir.Predicate
    positive: bool


@dataclass(frozen=True)
class Const:
    value: bool


@dataclass(frozen=True)
class AndN:
    args: tuple["Node", ...]


@dataclass(frozen=True)
class OrN:
    args: tuple["Node", ...]


@dataclass(frozen=True)
class EventuallyN:
    a: float
    b: float
    arg: "Node"


@dataclass(frozen=True)
class AlwaysN:
    a: float
    b: float
    arg: "Node"


@dataclass(frozen=True)
class UntilN:
    a: float
    b: float
    lhs: "Node"
    rhs: "Node"


Node = Union[Atom, Const, AndN, OrN, EventuallyN, AlwaysN, UntilN]


def _where(f: ir.Formula) -> str:
    pos = getattr(f, "pos", None)
    return f" (line {pos.line}, column {pos.column})" if pos is not None else ""


def to_nnf(f: ir.Formula, positive: bool = True) -> Node:
    """``f`` (or its negation) in negation normal form; refuses what the encoding lacks."""
    if isinstance(f, ir.TrueF):
        return Const(positive)
    if isinstance(f, ir.FalseF):
        return Const(not positive)
    if isinstance(f, ir.PREDICATES):
        return Atom(f, positive)
    if isinstance(f, ir.Not):
        return to_nnf(f.arg, not positive)
    if isinstance(f, (ir.And, ir.Or)):
        args = tuple(to_nnf(a, positive) for a in f.args)
        return AndN(args) if isinstance(f, ir.And) == positive else OrN(args)
    if isinstance(f, ir.Implies):
        return to_nnf(ir.Or((ir.Not(f.lhs), f.rhs)), positive)
    if isinstance(f, ir.Iff):
        return to_nnf(ir.And((ir.Or((ir.Not(f.lhs), f.rhs)), ir.Or((f.lhs, ir.Not(f.rhs))))),
                      positive)
    a, b = f.interval.a, f.interval.b
    if isinstance(f, ir.Eventually):
        arg = to_nnf(f.arg, positive)
        return EventuallyN(a, b, arg) if positive else AlwaysN(a, b, arg)
    if isinstance(f, ir.Always):
        arg = to_nnf(f.arg, positive)
        return AlwaysN(a, b, arg) if positive else EventuallyN(a, b, arg)
    if isinstance(f, ir.Until):
        if not positive:
            raise SpecError("the planner cannot encode a negated until (a release, "
                            f"'!(f U[{a:g},{b:g}] g)'){_where(f)}; state it without the "
                            "negation, or give training.warm_start waypoints instead")
        return UntilN(a, b, to_nnf(f.lhs, True), to_nnf(f.rhs, True))
    raise TypeError(f"not a formula: {f!r}")
