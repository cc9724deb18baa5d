"""Training goals: the formula split into conjuncts, simplified with what x0 already decides.

The tube must contain x0 at t = 0, so an atemporal premise that holds at x0 can never be
falsified by the tube: in ``S -> phi`` only ``phi`` can make the task robust, and exact or soft
max would otherwise hand all gradient to the pinned ``-S`` branch. Likewise a disjunct that is
an atemporal predicate negative at x0 can never be certified. Every step here only drops
branches, so a lower bound on the simplified goals is a lower bound on the full formula; the
verifier always checks the full formula.
"""

from __future__ import annotations

import numpy as np

from pinstt.stl import ir
from pinstt.stl.semantics import predicate_values


def _atemporal(f: ir.Formula) -> bool:
    return not isinstance(f, ir.TEMPORAL) and all(_atemporal(c) for c in ir.children(f))


def _value_at(f: ir.Formula, layout: ir.SignalLayout, x0: np.ndarray) -> float:
    """Robustness of an atemporal formula at the single point x0."""
    from pinstt.stl.backend import NUMPY
    from pinstt.stl.semantics import PointAlgebra, evaluate

    x = x0.reshape(1, -1)
    out = evaluate(f, lambda p: predicate_values(NUMPY, p, layout, x), PointAlgebra(NUMPY), 1.0,
                   x[..., 0])
    return float(out[0])


def training_goals(formula: ir.Formula, layout: ir.SignalLayout, x0: np.ndarray) -> list[ir.Formula]:
    """Conjuncts whose robustness lower bounds must each exceed delta."""
    if isinstance(formula, ir.And):
        return [g for a in formula.args for g in training_goals(a, layout, x0)]
    if isinstance(formula, ir.Implies) and _atemporal(formula.lhs) \
            and _value_at(formula.lhs, layout, x0) > 0:
        return training_goals(formula.rhs, layout, x0)
    if isinstance(formula, ir.Or):
        keep = tuple(a for a in formula.args
                     if not (_atemporal(a) and _value_at(a, layout, x0) < 0))
        if len(keep) == 1:
            return training_goals(keep[0], layout, x0)
        if keep:
            return [ir.Or(keep)]
    return [formula]
